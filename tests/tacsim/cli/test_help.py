"""`tacsim ... --help` shows every option's default (issue 16): walked over every verb and sub-verb."""

import argparse

from tacsim.cli.main import build_parser


def _parsers(parser, path=()):
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _parsers(sub, path + (name,))


def _shown(default) -> bool:
    return not (default is None or default is False or default == "" or default is argparse.SUPPRESS)


def test_every_option_with_a_default_shows_it():
    checked, missing = 0, []
    for path, parser in _parsers(build_parser()):
        text = " ".join(parser.format_help().split())  # undo argparse's line wrapping
        for action in parser._actions:
            if not action.option_strings or not _shown(action.default):
                continue
            if isinstance(action, (argparse._StoreTrueAction, argparse._StoreFalseAction, argparse._HelpAction)):
                continue
            checked += 1
            if f"default: {action.default}" not in text:
                missing.append(f"tacsim {' '.join(path)} {action.option_strings[0]} (default {action.default!r})")
    assert checked > 20
    assert not missing, "defaults not shown in --help: " + "; ".join(missing)


FLAGS = (argparse._StoreTrueAction, argparse._StoreFalseAction, argparse._HelpAction, argparse.BooleanOptionalAction,
         argparse._AppendAction, argparse._SubParsersAction)


def test_each_default_is_said_once_and_an_option_without_one_says_what_happens():
    """Issue 33 item 8: `--placement-scale` read "(default 1) (default: 1.0)"; `train cmp --steps` and
    `import-real --fps` said nothing of what they default to; `dataset view --out` had no help at all."""
    import re
    twice, silent = [], []
    for path, parser in _parsers(build_parser()):
        formatter = parser._get_formatter()
        for action in parser._actions:
            if not action.option_strings or isinstance(action, FLAGS):
                continue
            name = f"tacsim {' '.join(path)} {action.option_strings[0]}"
            text = formatter._expand_help(action) if action.help else ""
            if len(re.findall(r"\(default\b|default:", text)) > 1:
                twice.append(f"{name}: {text}")
            if not re.search(r"default|required", text, re.I) and not (action.required and text):
                silent.append(name)
    assert not twice, "defaults said twice: " + "; ".join(twice)
    assert not silent, "options that do not say what they default to: " + "; ".join(silent)


def test_a_missing_verb_module_is_an_error_not_a_vanished_verb(monkeypatch):
    """A renamed verb module used to be skipped silently, so its verb disappeared from --help (issue 34)."""
    import pytest

    from tacsim.cli import main

    monkeypatch.setattr(main, "COMMAND_MODULES", (*main.COMMAND_MODULES, "tacsim.cli.no_such_verb"))
    with pytest.raises(ModuleNotFoundError, match="no_such_verb"):
        main.build_parser()
