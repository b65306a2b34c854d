"""The README's first two commands stay true: CI runs the second verbatim; the first names a real
scenario and options the CLI accepts (the dry run itself is exercised in dryrun/test_dryrun.py).
Every other command of the READMEs is walked by test_docs_commands.py."""

import re
import shlex
from pathlib import Path

from convoy_mav.cli import create_parser

REPO = Path(__file__).resolve().parents[1]


def _commands() -> list[str]:
    text = (REPO / "README.md").read_text()
    return [b.strip() for b in re.findall(r"```sh\n(.*?)```", text, flags=re.S)][:2]


def test_ci_runs_the_readme_test_command():
    _, test_cmd = _commands()
    assert "pytest" in test_cmd and ".[test]" in test_cmd
    ci = (REPO / ".ci" / "run").read_text().splitlines()
    assert test_cmd in ci


def test_first_command_installs_and_runs_the_dry_run_on_the_default_scenario():
    main_cmd, _ = _commands()
    assert "pip install -e ." in main_cmd
    tail = main_cmd.split("&&")[-1].strip()
    argv = shlex.split(tail)
    assert argv[0] == "convoy-mav" and argv[1] == "dryrun"
    args = create_parser().parse_args(argv[1:])
    assert (REPO / args.scenario).is_file() and Path(args.scenario).name == "default.toml"
