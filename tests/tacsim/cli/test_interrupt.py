"""Ctrl-C at any moment of a command: exit 130 and one line (issue 33 item 2; the native side is
tests/tacsim/test_world.py's unread-picture test)."""

import os
import signal

from tacsim.cli import main as cli


def test_ctrl_c_while_the_verbs_are_imported_gives_one_line_and_130(monkeypatch, capsys):
    def interrupted():
        raise KeyboardInterrupt
    monkeypatch.setattr(cli, "build_parser", interrupted)
    assert cli.main(["generate"]) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["tacsim: interrupted; nothing was kept"]


def test_the_handler_is_installed_for_the_command_and_given_back(monkeypatch, capsys):
    seen = []

    def verb(args):
        seen.append(signal.getsignal(signal.SIGINT))
        os.kill(os.getpid(), signal.SIGINT)  # a real signal, delivered to the verb as KeyboardInterrupt
        raise AssertionError("not interrupted")
    parser = cli.build_parser()
    parser.set_defaults(func=verb, command="doctor")
    monkeypatch.setattr(cli, "build_parser", lambda: parser)
    before = signal.getsignal(signal.SIGINT)
    assert cli.main([]) == 130
    assert seen[0] is not before and signal.getsignal(signal.SIGINT) is before
    assert capsys.readouterr().err.strip().splitlines() == ["tacsim doctor: interrupted; nothing was kept"]
