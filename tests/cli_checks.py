"""Shared checks of the command line's answer to bad input: one line, exit 2, no traceback."""

from fmu_drill.cli import main


def run_cli(argv, capsys):
    """Run the CLI in process; (status, stdout, stderr)."""
    rc = main(argv)
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def assert_one_line(rc, err, *words, code=2):
    """Exit ``code`` with exactly one line 'fmu-drill: error: ...' naming every word."""
    assert rc == code, err
    assert err.count("\n") == 1 and err.startswith("fmu-drill: error: "), err
    assert "Traceback" not in err
    for w in words:
        assert w in err, (w, err)
