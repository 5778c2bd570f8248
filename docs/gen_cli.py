"""MkDocs hook: the command-line reference, generated from `dfgrasp.cli`'s parser at build time.

`docs/reference/cli.md` holds the marker line ``<!-- bench-cli -->``; the hook replaces it by
one section per command and subcommand (usage, description, a table of the arguments), read
from the argparse parser itself, so the page cannot drift from the code.
"""

from __future__ import annotations

import argparse
import functools

from dfgrasp import cli

MARKER = "<!-- bench-cli -->"
WIDTH = 88  # usage lines wrap here, whatever the terminal of the build


def _cell(text: str) -> str:
    return " ".join(text.split()).replace("|", "\\|")


def _names(action: argparse.Action) -> str:
    if action.option_strings:
        value = f" {action.metavar or action.dest.upper()}" if action.nargs != 0 else ""
        return ", ".join(f"`{s}{value}`" for s in action.option_strings)
    return f"`{action.metavar or action.dest}`"


def _help(action: argparse.Action) -> str:
    parts = [action.help or ""]
    if action.choices is not None and not isinstance(action, argparse._SubParsersAction):
        parts.append("one of " + ", ".join(f"`{c}`" for c in action.choices))
    if action.required and action.option_strings:
        parts.append("required")
    return _cell("; ".join(p for p in parts if p))


def _subcommands(parser: argparse.ArgumentParser) -> list[tuple[str, argparse.ArgumentParser]]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return list(action.choices.items())
    return []


def _section(parser: argparse.ArgumentParser, depth: int) -> list[str]:
    parser.formatter_class = functools.partial(argparse.HelpFormatter, width=WIDTH)
    lines = [f"{'#' * depth} `{parser.prog}`", "", "```", parser.format_usage().strip(), "```", ""]
    if parser.description:
        lines += [_cell(parser.description), ""]
    rows = [a for a in parser._actions if not isinstance(a, (argparse._HelpAction,
                                                              argparse._SubParsersAction))]
    if rows:
        lines += ["| argument | meaning |", "|---|---|"]
        lines += [f"| {_names(a)} | {_help(a)} |" for a in rows]
        lines.append("")
    subs = _subcommands(parser)
    if subs:
        helps = {a.dest: a.help for a in _sub_actions(parser)}
        lines += ["| command | what it does |", "|---|---|"]
        lines += [f"| `{parser.prog} {name}` | {_cell(helps.get(name) or '')} |"
                  for name, _ in subs]
        lines.append("")
    for _, sub in subs:
        lines += _section(sub, min(depth + 1, 4))
    return lines


def _sub_actions(parser: argparse.ArgumentParser) -> list[argparse.Action]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return action._choices_actions
    return []


def cli_markdown() -> str:
    """The reference of every `bench` command, as markdown."""
    return "\n".join(_section(cli._parser(), 2))


def on_page_markdown(markdown: str, page, config, files) -> str:
    if MARKER not in markdown:
        return markdown
    return markdown.replace(MARKER, cli_markdown())
