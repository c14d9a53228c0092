"""One command-line convention: the same option names for the same things on every command.

The rules walk ``build_parser()``, so a new command that breaks them fails here; the old spellings
(kept hidden so no script breaks) must still parse to the same values."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest
from fmdistance.cli import EXIT_USAGE, build_parser, main

#: commands that read a library but do not select one rig of it: ``index`` and ``reproduce`` write
#: theirs, ``serve`` shows every rig, ``duplicates`` finds copies across rigs (rig copies among them)
NO_SKELETON = {"index", "reproduce", "serve", "duplicates"}
#: commands that print a table (rows for people, or for tools)
PRINTS_TABLE = {"profile", "search", "evaluate", "sweep", "outliers", "find", "segment", "label", "duplicates"}


def _commands(parser: argparse.ArgumentParser, prefix: str = ""):
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    for a in subs:
        for name, sub in a.choices.items():
            yield from _commands(sub, f"{prefix}{name} ")
    if prefix and not subs:
        yield prefix.strip(), parser


COMMANDS = dict(_commands(build_parser()))


def _visible(p: argparse.ArgumentParser) -> list[argparse.Action]:
    return [a for a in p._actions if a.help != argparse.SUPPRESS]


def _option(p: argparse.ArgumentParser, flag: str) -> argparse.Action | None:
    return p._option_string_actions.get(flag)


def _is_path(action: argparse.Action) -> bool:
    return action.type is Path or type(action).__name__ == "_PathOrOldFormat"


def test_the_walk_finds_every_command():
    assert {"profile", "info", "index", "search", "evaluate", "find", "segment", "label", "duplicates",
            "serve", "reproduce", "demo", "datasets cmu"} <= set(COMMANDS)  # fmt: skip


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_same_names_for_the_same_things(name):
    p = COMMANDS[name]
    dests = {a.dest: a for a in _visible(p)}
    if "library" in dests:  # a library: -l/--library (and --skeleton where one rig can be picked)
        assert {"-l", "--library"} <= set(dests["library"].option_strings), name
        if name not in NO_SKELETON:
            assert _option(p, "--skeleton") is not None, f"{name} reads a library but has no --skeleton"
    if "feature_set" in dests:
        assert {"-f", "--feature-set"} <= set(dests["feature_set"].option_strings), name
    if "labels" in dests:
        assert dests["labels"].option_strings == ["--labels"], name
    for a in _visible(p):
        if any("progress" in s for s in a.option_strings):
            assert a.option_strings == ["--no-progress"], (name, a.option_strings)
    for flag in ("-o", "--output"):  # -o/--output is always a path
        a = _option(p, flag)
        if a is not None and a.help != argparse.SUPPRESS:
            assert _is_path(a), f"{name} {flag} is not a path"
    if _option(p, "-o") is not None and _option(p, "-o").dest != "figure":
        assert "--output" in _option(p, "-o").option_strings, name


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_one_output_format_option(name):
    p = COMMANDS[name]
    formats = [a for a in p._actions if a.choices and "table" in a.choices]
    visible = [a for a in formats if a.help != argparse.SUPPRESS]
    assert len(visible) <= 1, name
    for a in visible:
        assert a.option_strings == ["--format", "-O"] and a.dest == "format", (name, a.option_strings)
    assert all(a.dest == "format" for a in formats), name  # hidden old spellings set the same value
    if name in PRINTS_TABLE:
        assert visible, f"{name} prints a table but has no --format"
        if "json" in visible[0].choices:
            j = _option(p, "--json")
            assert j is not None and j.const == "json" and j.dest == "format", name
    if _option(p, "-O") is not None:
        assert _option(p, "-O").dest == "format", name


def _parse(*argv: str) -> argparse.Namespace:
    return build_parser().parse_args(list(argv))


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["profile", "a.bvh", "--output", "json"], {"format": "json"}),
        (["profile", "a.bvh", "-O", "csv"], {"format": "csv"}),
        (["profile", "a.bvh"], {"format": "table"}),
        (["search", "q", "-l", "x.fmd", "--output", "csv"], {"format": "csv"}),
        (["evaluate", "-l", "x.fmd", "--json"], {"format": "json"}),
        (["evaluate", "-l", "x.fmd", "--output", "json"], {"format": "json"}),
        (["sweep", "-l", "x.fmd", "--output", "csv"], {"format": "csv"}),
        (["outliers", "-l", "x.fmd", "--output", "json"], {"format": "json"}),
        (["find", "q", "-l", "x.fmd", "--output", "json", "--skeleton", "ab"], {"format": "json", "skeleton": "ab"}),
        (["segment", "t.bvh", "--output", "csv", "-o", "f.png"], {"format": "csv", "figure": Path("f.png")}),
        (["label", "x.fmd", "--out", "s.csv", "--output", "json"],
         {"library_arg": "x.fmd", "out": Path("s.csv"), "format": "json"}),
        (["label", "x.fmd", "-o", "s.csv", "-O", "csv"], {"out": Path("s.csv"), "format": "csv"}),
        (["label", "-l", "x.fmd", "--format", "json"], {"library": Path("x.fmd"), "format": "json"}),
        (["duplicates", "x.fmd", "--format", "csv", "-o", "d.csv"], {"format": "csv", "output": Path("d.csv")}),
        (["duplicates", "-l", "x.fmd", "--json"], {"library": Path("x.fmd"), "format": "json"}),
        (["demo", "--out", "d"], {"out": Path("d")}),
        (["demo", "-o", "d"], {"out": Path("d")}),
        (["reproduce", "--data", "d", "--library", "x.fmd"], {"library": Path("x.fmd")}),
        (["reproduce", "--data", "d", "-l", "x.fmd"], {"library": Path("x.fmd")}),
    ],
)
def test_old_and_new_spellings_parse(argv, expected):
    args = _parse(*argv)
    assert {k: getattr(args, k, None) for k in expected} == expected


@pytest.mark.parametrize("argv", [["label"], ["duplicates"], ["label", "a.fmd", "-l", "b.fmd"]])
def test_a_library_is_given_once(argv, capsys):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == EXIT_USAGE
    assert "-l LIBRARY" in capsys.readouterr().err


def test_help_hides_the_old_spellings():
    text = COMMANDS["label"].format_help()
    assert "--format" in text and "--out " not in text and "-o OUT" not in text
    assert "--output" in COMMANDS["label"].format_help()  # the path, -o/--output
