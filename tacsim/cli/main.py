"""Entry point of the `tacsim` console script.

Each verb lives in its own module that exposes ``register(subparsers)``; the module adds its parser
and sets ``func`` (called with the parsed namespace, returning an exit code). The CLI is the one
place that may import every package, so packages further down the data flow (assets, tasks,
randomization, policy) contribute their verbs here by module name, imported only when listed.
Heavy imports belong inside the ``func`` so that ``tacsim --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
import signal
import sys

# Module names of the verb providers, in the order `tacsim --help` lists them.
COMMAND_MODULES = (
    "tacsim.cli.doctor",
    "tacsim.cli.press",
    "tacsim.cli.sensor",
    "tacsim.cli.demo",
    "assets.cli",
    "tacsim.cli.rollout",
    "randomization.cli",
    "policy.cli",
    "policy.eval.cli",
    "experiments.cli",
)


# What an interrupted verb leaves behind that the same command resumes from (written atomically).
RESUMABLE = {
    "generate": "finished shards are kept",
    "train": "the last checkpoint is kept",
    "eval": "finished episodes are kept",
    "experiment": "finished stages are kept",
}


class CLIError(Exception):
    """A user error: printed as one line, exit code 2, no traceback."""


class _DefaultsFormatter(argparse.HelpFormatter):
    """`--help` shows each option's default once: the value, "none" for an option that does nothing unless
    given, nothing for a flag or a required option, and a help's own words where it states its default."""

    def _get_help_string(self, action):
        text = action.help or ""
        d = action.default
        # `is`, not `in`: 0 == False, and a default of 0 is worth showing. A help that states its default
        # itself ("(default 1; 0 = ...)", "default: the preset's") keeps its words: shown once, not twice.
        if "%(default)" in text or re.search(r"\(default\b|default:", text) or d is False \
                or d is argparse.SUPPRESS or not action.option_strings or action.required:
            return text
        if isinstance(action, (argparse._StoreTrueAction, argparse._StoreFalseAction, argparse.BooleanOptionalAction)):
            return text
        if d is None or d == "":  # nothing given, nothing done: say so rather than nothing
            return text if "required" in text else f"{text} (default: none)".lstrip()
        return f"{text} (default: %(default)s)"


class _StoreOnce(argparse._StoreAction):
    """An option that takes a value may be given once: `--task A --task B` kept B and dropped A silently."""

    def __call__(self, parser, namespace, values, option_string=None):
        given = namespace.__dict__.setdefault("_tacsim_given", {})
        if self.dest in given:
            parser.error(f"{option_string} given twice ({given[self.dest]!r}, then {values!r}); give it once"
                         + (" (a comma list names several)" if self.dest in ("task", "perturb", "dr", "views") else ""))
        given[self.dest] = values
        super().__call__(parser, namespace, values, option_string)


class _Parser(argparse.ArgumentParser):
    """Every parser of the CLI, verbs and sub-verbs alike (they inherit the class), shows defaults and
    refuses an option given twice."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", _DefaultsFormatter)
        super().__init__(*args, **kwargs)
        self.register("action", None, _StoreOnce)
        self.register("action", "store", _StoreOnce)

    def parse_known_args(self, args=None, namespace=None):
        ns, rest = super().parse_known_args(args, namespace)
        ns.__dict__.pop("_tacsim_given", None)
        return ns, rest

    def add_argument(self, *args, **kwargs):
        # argparse prints no line at all for an option without help, so its default would stay hidden.
        d = kwargs.get("default")
        if "help" not in kwargs and args and str(args[0]).startswith("-") and not (d is False or kwargs.get("required")):
            kwargs["help"] = "default: none" if d is None or d == "" else "default: %(default)s"
        return super().add_argument(*args, **kwargs)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="tacsim", description="tacsim: visuo-tactile robot simulation (PyBullet + SAPIEN + GelSight "
                                   "optics), randomized data factory and tactile policy tools.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMAND_MODULES:
        # Every verb module exists: a renamed or missing one is an error here, not a verb that quietly
        # disappears from --help (issue 34).
        importlib.import_module(name).register(sub)
    return parser


class _CtrlC:
    """SIGINT from the moment `main` starts: the first raises KeyboardInterrupt (the verb unwinds, closes
    what it opened and main prints one line); a second one while that runs exits at once, with one line
    too, instead of interrupting the clean-up half way. An ignored SIGINT (a background job) stays ignored."""

    def __init__(self, restore: bool = True):
        self.count = 0
        self.previous = None
        self.restore = restore  # in-process callers (tests) get their handler back

    def __enter__(self):
        import threading
        if threading.current_thread() is threading.main_thread() \
                and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            self.previous = signal.signal(signal.SIGINT, self._handle)
        return self

    def _handle(self, signum, frame):
        self.count += 1
        if self.count > 1:
            sys.stderr.flush()
            os.write(2, b"\ntacsim: interrupted again while stopping; exiting now\n")
            os._exit(130)
        raise KeyboardInterrupt

    def __exit__(self, *exc):
        if self.previous is None:
            return
        if self.restore:
            signal.signal(signal.SIGINT, self.previous)
        else:  # the console script: a Ctrl-C while the interpreter shuts down just ends it
            signal.signal(signal.SIGINT, lambda *_: os._exit(130))


def main(argv: list[str] | None = None) -> int:
    with _CtrlC(restore=argv is not None):
        command = None
        try:
            parser = build_parser()
            args = parser.parse_args(argv)
            command = args.command
            if not getattr(args, "func", None):
                parser.print_help()
                return 2
            try:
                code = int(args.func(args) or 0)
                sys.stdout.flush()  # here, not at exit: a closed pipe is then caught below
                return code
            except (CLIError, ValueError, FileNotFoundError) as exc:
                print(f"tacsim {args.command}: error: {exc}", file=sys.stderr)
                return 2
            except BrokenPipeError:
                # The reader went away (`tacsim dataset info DIR | head -1`): stop quietly, as other tools do.
                # Python's own flush at exit would raise again, so stdout now points at /dev/null.
                os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
                return 128 + signal.SIGPIPE
        except KeyboardInterrupt:
            import shlex
            kept = RESUMABLE.get(command)
            words = shlex.join(["tacsim", *(sys.argv[1:] if argv is None else argv)])
            tail = f"{kept}; resume with the same command: {words}" if kept else "nothing was kept"
            print(f"\ntacsim{' ' + command if command else ''}: interrupted; {tail}", file=sys.stderr)
            return 130


if __name__ == "__main__":
    sys.exit(main())
