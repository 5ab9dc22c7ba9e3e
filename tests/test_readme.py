"""The README's two set-up commands exist, and CI runs the test command."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    return [line.strip() for line in text.splitlines() if line.startswith("    sh scripts/setup.sh")]


def test_readme_has_exactly_two_setup_commands():
    cmds = _commands()
    assert len(cmds) == 2, cmds
    assert cmds[0].endswith("tessera demo")
    assert "pytest" in cmds[1]


def test_ci_runs_the_readme_test_command():
    ci = (ROOT / ".ci" / "run").read_text()
    assert _commands()[1] in ci


def _synopsis() -> dict[str, str]:
    """The README's command-line synopsis by subcommand: every line of the block after
    '## Command line' that starts 'tessera NAME', with its continuation lines."""
    text = (ROOT / "README.md").read_text().split("## Command line", 1)[1]
    out: dict[str, str] = {}
    name = None
    for line in text.splitlines()[1:]:
        if line.strip() and not line.startswith("    "):
            break
        usage = re.split(r"\s{3,}", line.strip())[0]   # what follows three spaces describes it
        words = usage.split()
        if words[:1] == ["tessera"]:
            name = words[1]
            out[name] = out.get(name, "") + " " + usage
        elif name and words:
            out[name] += " " + usage
    return out


def test_readme_synopsis_lists_the_options_of_every_subcommand():
    """Each subcommand's options in --help and in the README's synopsis are the same ('-o' for
    '--output' counts; '[tessellation options]' and '[decompose options]' stand for the option
    groups the commands share; 'tessera COMMAND' lists what every command takes)."""
    import argparse

    from core.cli import _add_decompose_options, _add_tessellation_options, _parser

    def group(add) -> set[str]:
        p = argparse.ArgumentParser(add_help=False)
        add(p)
        return {s for a in p._actions for s in a.option_strings}

    groups = {"[tessellation options]": group(_add_tessellation_options),
              "[decompose options]": group(_add_decompose_options)}
    parser = _parser()
    [sub] = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    synopsis = _synopsis()
    every = synopsis.get("COMMAND", "")
    problems = []
    for name, sub_parser in sub.choices.items():
        if name not in synopsis:
            problems.append(f"'tessera {name}' is not in the README's synopsis")
            continue
        text = synopsis[name] + every
        shown = set(re.findall(r"(?<![\w-])--?[a-z][\w-]*", text))
        for placeholder, options in groups.items():
            if placeholder in text:
                shown |= options
        actions = [a for a in sub_parser._actions if a.option_strings and "--help" not in a.option_strings]
        problems += [f"tessera {name}: {a.option_strings[-1]} is in --help but not in the README"
                     for a in actions if not shown & set(a.option_strings)]
        known = {s for a in actions for s in a.option_strings}
        problems += [f"tessera {name}: the README shows {o}, which --help does not know" for o in sorted(shown - known)]
    top = [s for a in parser._actions for s in a.option_strings if s.startswith("--") and s != "--help"]
    problems += [f"tessera {o} is not in the README" for o in top if o not in " ".join(synopsis.values())]
    assert not problems, "\n".join(problems)
