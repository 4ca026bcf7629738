"""Big jobs off the server's process: worker processes with bounded admission and the functions they run."""
