"""The one in-process CLI runner the tests share."""

from dadbench.cli import main


def run_cli(argv, capsys):
    """Run ``dadbench.cli.main`` in-process: (exit code, stdout, stderr)."""
    try:
        main([str(a) for a in argv])
        code = 0
    except SystemExit as exc:
        code = exc.code or 0
    out = capsys.readouterr()
    return code, out.out, out.err
