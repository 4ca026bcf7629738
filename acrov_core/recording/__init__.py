"""A run as data: the recorded row, time series, recordings on disk (CSV), MCAP files and their topics."""
