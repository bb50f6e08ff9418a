"""`dwmr` run in this process, as the tests call it."""
from dwmr import cli


def run_cli(capsys, *args) -> tuple[int, str, str]:
    """(exit status, stdout, stderr) of `dwmr ARGS`; argparse's own errors are statuses too."""
    try:
        code = cli.main(list(args))
    except SystemExit as exc:  # argparse's errors
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err
