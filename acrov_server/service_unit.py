"""``acrov service install``: the systemd unit that starts ``acrov serve`` at boot and restarts it on failure.

Two kinds (``docs/install.md``):

- ``--user`` (the pilot's laptop, a companion computer's login): ``~/.config/systemd/user/acrov.service``;
  the token in ``~/.config/acrov/token`` (mode 0600: this user only), named by ``ACROV_TOKEN_FILE``.
- system-wide (root; a companion computer that nobody logs into): ``/etc/systemd/system/acrov.service``
  running as ``--run-as USER`` in the ``dialout`` group; the token in ``/etc/acrov/token`` (0600, root)
  handed to the service by systemd's ``LoadCredential=`` (a private copy only the service can read).

A bad configuration exits 2: the unit does not restart on that (``RestartPreventExitStatus=2``).
"""

from __future__ import annotations

import argparse
import os
import secrets
import shlex
import sys
from pathlib import Path

from acrov_core.errors import UserError

__all__ = ["unit_text", "ensure_token_file", "add_subparsers", "UNIT_NAME"]

UNIT_NAME = "acrov.service"


def _exec_start(config: Path | None) -> str:
    script = Path(sys.executable).parent / "acrov"
    argv = [str(script)] if script.exists() else [sys.executable, "-m", "acrov_server.cli"]
    argv.append("serve")
    if config is not None:
        argv += ["--config", str(config.resolve())]
    return shlex.join(argv)


def unit_text(*, user: bool, config: Path | None, token_file: Path, run_as: str | None = None) -> str:
    """The unit file's text.

    Parameters
    ----------
    user : bool
        A user unit (``systemctl --user``), else a system one.
    config : Path, optional
        The configuration file ``acrov serve`` reads.
    token_file : Path
        The file holding the pilot token (user unit: read directly; system unit: by ``LoadCredential``).
    run_as : str, optional
        System unit: the account it runs as (default: root, which is not advised).
    """
    lines = ["[Unit]", "Description=AC-ROV operator server (acrov serve)", "Documentation=file:docs/install.md",
             "After=network-online.target", "Wants=network-online.target", "", "[Service]", "Type=exec",
             f"ExecStart={_exec_start(config)}",
             "Restart=on-failure", "RestartSec=2",
             "# exit 2: a bad setting, which a restart does not mend (journalctl --user -u acrov says which)"
             if user else "# exit 2: a bad setting, which a restart does not mend (journalctl -u acrov says which)",
             "RestartPreventExitStatus=2",
             "Environment=PYTHONUNBUFFERED=1",
             "Environment=NUMBA_CACHE_DIR=%C/acrov-numba"]
    if user:
        lines.append(f"Environment=ACROV_TOKEN_FILE={token_file}")
    else:
        lines += [f"LoadCredential=acrov-token:{token_file}", "Environment=ACROV_TOKEN_FILE=%d/acrov-token"]
        if run_as:
            lines += [f"User={run_as}", "SupplementaryGroups=dialout"]
        lines += ["NoNewPrivileges=yes", "ProtectSystem=full"]
    lines += ["", "[Install]", f"WantedBy={'default.target' if user else 'multi-user.target'}", ""]
    return "\n".join(lines)


def ensure_token_file(path: Path) -> bool:
    """Create ``path`` with a new token, readable by its owner only, if it does not exist; True if created.

    An existing file is kept, its mode tightened to 0600.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.exists():
        os.chmod(path, 0o600)
        return False
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as fh:
        fh.write(secrets.token_urlsafe(24) + "\n")
    return True


def _cmd_install(args: argparse.Namespace) -> int:
    home = Path.home()
    config_home = Path(os.environ.get("XDG_CONFIG_HOME") or home / ".config")
    if args.user:
        unit_dir = config_home / "systemd" / "user"
        token_file = Path(args.token_file) if args.token_file else config_home / "acrov" / "token"
    else:
        if os.geteuid() != 0 and not args.print:
            raise UserError("a system unit needs root (sudo acrov service install --run-as USER), or use --user")
        unit_dir = Path("/etc/systemd/system")
        token_file = Path(args.token_file) if args.token_file else Path("/etc/acrov/token")
    config = Path(args.config) if args.config else None
    if config is not None and not config.is_file():
        raise UserError(f"--config {config}: no such file (acrov config example {config} writes one)")
    text = unit_text(user=args.user, config=config, token_file=token_file.resolve(), run_as=args.run_as)
    if args.print:
        sys.stdout.write(text)
        return 0
    try:
        created = ensure_token_file(token_file)
        unit_dir.mkdir(parents=True, exist_ok=True)
        (unit_dir / UNIT_NAME).write_text(text)
    except OSError as exc:
        raise UserError(f"cannot write the unit or the token: {exc}") from None
    ctl = "systemctl --user" if args.user else "sudo systemctl"
    print(f"wrote {unit_dir / UNIT_NAME}")
    print(f"token: {token_file} ({'created' if created else 'kept'}, mode 0600; the console URL carries it: "
          f"cat {token_file})")
    print(f"start it now and at every boot: {ctl} daemon-reload && {ctl} enable --now acrov")
    if args.user:
        print(f"start it at boot before anyone logs in: sudo loginctl enable-linger {os.environ.get('USER', 'USER')}")
    print(f"its log: journalctl {'--user ' if args.user else ''}-u acrov -f")
    return 0


def add_subparsers(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register ``acrov service install``."""
    service = sub.add_parser("service", help="the systemd unit that starts acrov serve at boot")
    service_sub = service.add_subparsers(dest="service_command", required=True)
    install = service_sub.add_parser("install", help="write the unit (restart on failure; the token from a file "
                                                     "only the service reads) and say how to enable it")
    install.add_argument("--user", action="store_true", help="a user unit (~/.config/systemd/user), no root needed")
    install.add_argument("--config", default=None, metavar="FILE", help="the configuration file acrov serve reads")
    install.add_argument("--token-file", default=None, metavar="FILE",
                         help="the token's file (default ~/.config/acrov/token, or /etc/acrov/token for a system "
                              "unit); created with a new token if missing")
    install.add_argument("--run-as", default=None, metavar="USER", help="system unit: the account it runs as")
    install.add_argument("--print", action="store_true", help="print the unit, write nothing")
    install.set_defaults(func=_cmd_install)
