"""The one in-process CLI runner the tests share, and what interrupt tests' children need."""

import signal

from dadbench.cli import main


def default_sigint() -> None:
    """``preexec_fn`` for a child that the test interrupts: SIGINT back to its default.
    A suite started in the background (``cmd &`` in a non-interactive shell) inherits
    SIGINT ignored, and Python then installs no KeyboardInterrupt handler, so the child
    would never see the test's Ctrl-C."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def run_cli(argv, capsys):
    """Run ``dadbench.cli.main`` in-process: (exit code, stdout, stderr)."""
    try:
        main([str(a) for a in argv])
        code = 0
    except SystemExit as exc:
        code = exc.code or 0
    out = capsys.readouterr()
    return code, out.out, out.err
