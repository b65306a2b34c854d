"""Every command in the READMEs runs as written.

The READMEs are README.md and the ones beside the code (convoy_mav/*/README.md). Every line of
every ```sh block is split into simple commands (at `&&`, `;`, `|`, `&`, and into `bash -c '...'`
under `unshare`) and each is checked:

- `convoy-mav ...` parses with the real CLI parser (`convoy_mav.cli.create_parser`); the scenario
  it names exists, and a plan directory it uploads or starts is one a `plan --out` of the same
  README writes;
- `python -m convoy_mav.X ...` parses with that module's own parser (its `main(argv)` is called
  with `parse_args`/`parse_known_args` stopped right after parsing, so nothing runs); options a
  lab runner hands on to `convoy-mav dryrun` parse with the CLI's parser;
- `python -m pytest ...` names test paths that exist and markers pyproject.toml registers;
- install lines (`python3 -m venv`, `. .venv/bin/activate`, `pip install -e`) name extras that
  exist; anything else is refused, so a README cannot gain a command this test does not know.

Two kinds of block are also RUN:

- a block preceded by `<!-- docs-test: run -->` (README.md's worked example: plan, fake vehicles,
  upload, start) runs with bash, exactly as written, in a temporary directory that has the
  repository's `missions/`, with the venv's `bin/` first on PATH. The only change is the ports:
  every UDP port the block gives `convoy-mav sim --port` (BASE, or BASE..BASE+N-1 without
  `--shared-port`) is replaced, wherever the block names it (`--port BASE`, `...:BASE`), by a
  port on 127.0.0.1 free at the time, so the test does not collide with anything else on the
  machine. bash runs in its own process group and the whole group is killed afterwards, so every
  process the block starts is stopped even when a command fails;
- a command that needs ArduPilot's or PX4's own SITL (`ARDUPLANE=...`, `PX4_SITL_DIR=...`) runs
  only when that variable is set in the environment (its value replaces the README's path) and
  the test runs as root (the lab enters a private network namespace); skipped otherwise. These
  take minutes to hours (the fidelity matrix), so they are opt-in like the other SITL tests
  (markers `arduplane`, `px4`).

The first two commands of README.md (install + dry run, install + tests) are also checked by
test_readme.py; CI runs the second verbatim.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import inspect
import os
import re
import shlex
import signal
import socket
import subprocess
import sys
import tempfile
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path
from unittest import mock

import pytest

from convoy_mav.cli import create_parser

REPO = Path(__file__).resolve().parents[1]
DOCS = [REPO / "README.md", *sorted((REPO / "convoy_mav").glob("*/README.md"))]
RUN_MARK = "<!-- docs-test: run -->"
SITL_VARS = {"ARDUPLANE": "arduplane", "PX4_SITL_DIR": "px4"}
PYPROJECT = tomllib.loads((REPO / "pyproject.toml").read_text())
MARKERS = {m.split(":")[0].strip() for m in PYPROJECT["tool"]["pytest"]["ini_options"]["markers"]}
RUN_TIMEOUT_S = 240.0      # one run block, wall seconds (the worked example takes about 40 s)


@dataclass(frozen=True)
class Block:
    doc: Path
    index: int             # 0-based, among the doc's sh blocks
    run: bool              # preceded by RUN_MARK
    text: str

    @property
    def id(self) -> str:
        doc = self.doc.relative_to(REPO) if self.doc.is_relative_to(REPO) else self.doc
        return f"{doc}#{self.index + 1}"


@dataclass(frozen=True)
class Command:
    block: Block
    line: str              # the README line it comes from
    env: dict              # NAME=VALUE assignments before it
    argv: tuple[str, ...]
    background: bool       # followed by `&`


def blocks(doc: Path) -> list[Block]:
    text = doc.read_text()
    out = []
    for i, m in enumerate(re.finditer(rf"(?:^({re.escape(RUN_MARK)})\n)?^```sh\n(.*?)^```", text, flags=re.S | re.M)):
        out.append(Block(doc, i, bool(m.group(1)), m.group(2)))
    return out


def _split(line: str) -> list[tuple[list[str], bool]]:
    """Simple commands of one shell line: (words, followed by `&`)."""
    lex = shlex.shlex(line, posix=True, punctuation_chars="&|;")
    lex.whitespace_split = True
    out, cur = [], []
    for tok in lex:
        if tok in ("&&", ";", "|", "||", "&"):
            if cur:
                out.append((cur, tok == "&"))
            cur = []
        else:
            cur.append(tok)
    if cur:
        out.append((cur, False))
    return out


def _commands_of(block: Block, line: str, text: str, env: dict | None = None) -> list[Command]:
    out = []
    for words, bg in _split(text):
        e = dict(env or {})
        while words and re.fullmatch(r"[A-Z_][A-Z0-9_]*=.*", words[0]):
            k, _, v = words.pop(0).partition("=")
            e[k] = v
        if words and words[0] == "exec":
            words = words[1:]
        if words and words[0] == "unshare":
            # unshare [-n ...] bash -c 'SCRIPT': check the script's commands
            rest = words[1:]
            while rest and rest[0].startswith("-"):
                rest = rest[1:]
            assert rest[:2] == ["bash", "-c"] and len(rest) == 3, f"{block.id}: unshare expects bash -c SCRIPT: {line}"
            out += _commands_of(block, line, rest[2], e)
            continue
        if words:
            out.append(Command(block, line, e, tuple(words), bg))
    return out


def lines(block: Block) -> list[str]:
    joined = block.text.replace("\\\n", " ")
    return [ln.strip() for ln in joined.splitlines() if ln.strip() and not ln.strip().startswith("#")]


def commands(doc: Path) -> list[Command]:
    return [c for b in blocks(doc) for ln in lines(b) for c in _commands_of(b, ln, ln)]


ALL = [c for d in DOCS for c in commands(d)]


# --- parsing ---------------------------------------------------------------------------------

class _Parsed(Exception):
    def __init__(self, ns, rest):
        super().__init__("parsed")
        self.ns, self.rest = ns, rest


def _module_parse(module: str, argv: list[str]) -> tuple[argparse.Namespace, list[str]]:
    """Parse argv with module's own parser: its main(argv) is called and stopped right after
    parse_args / parse_known_args returns (argparse.ArgumentParser patched for the call)."""
    mod = importlib.import_module(module)
    main = getattr(mod, "main", None)
    assert callable(main), f"{module} has no main()"
    if not inspect.signature(main).parameters:
        assert not argv, f"{module} takes no arguments, the README gives {argv}"
        return argparse.Namespace(), []
    real_known = argparse.ArgumentParser.parse_known_args

    def known(self, args=None, namespace=None):
        ns, rest = real_known(self, args, namespace)
        raise _Parsed(ns, rest)

    def parse(self, args=None, namespace=None):
        ns, rest = real_known(self, args, namespace)
        if rest:
            self.error(f"unrecognized arguments: {' '.join(rest)}")
        raise _Parsed(ns, [])

    with mock.patch.object(argparse.ArgumentParser, "parse_known_args", known), \
         mock.patch.object(argparse.ArgumentParser, "parse_args", parse):
        try:
            main(argv)
        except _Parsed as p:
            return p.ns, p.rest
        except SystemExit as exc:
            pytest.fail(f"python -m {module} {shlex.join(argv)}: refused by its parser (exit {exc.code})")
    pytest.fail(f"python -m {module}: main() returned without parsing its arguments")


def _cli_parse(argv: list[str], where: str) -> argparse.Namespace:
    try:
        return create_parser().parse_args(argv)
    except SystemExit as exc:
        pytest.fail(f"{where}: convoy-mav {shlex.join(argv)}: refused by the CLI's parser (exit {exc.code})")


def _plan_out_dirs(doc: Path) -> set[str]:
    dirs = set()
    for c in commands(doc):
        if c.argv[:2] == ("convoy-mav", "plan"):
            ns = create_parser().parse_args(list(c.argv[1:]))
            if ns.out:
                dirs.add(os.path.normpath(ns.out))
    return dirs


def _check_scenario(path: str, where: str, *, plan_dir_ok: bool, doc: Path) -> None:
    if plan_dir_ok and os.path.normpath(path) in _plan_out_dirs(doc):
        return
    assert (REPO / path).is_file(), f"{where}: scenario {path} does not exist"


def _check_pytest(argv: list[str], where: str) -> None:
    it = iter(argv)
    for a in it:
        if a == "-m":
            expr = next(it)
            names = set(re.findall(r"[A-Za-z_][A-Za-z0-9_]*", expr)) - {"and", "or", "not"}
            assert names <= MARKERS, f"{where}: pytest -m {expr}: marker not in pyproject.toml"
        elif a in ("-n", "--dist", "-k", "-p", "--timeout"):
            next(it)
        elif not a.startswith("-"):
            assert (REPO / a.split("::")[0]).exists(), f"{where}: pytest path {a} does not exist"


def check_command(c: Command) -> None:
    where = f"{c.block.id}: {c.line}"
    argv = list(c.argv)
    for k in c.env:
        assert k in SITL_VARS or k.startswith("ARDUPLANE"), f"{where}: unexpected variable {k}"
    if argv[0] == "convoy-mav":
        ns = _cli_parse(argv[1:], where)
        if ns.command in ("plan", "dryrun"):
            _check_scenario(ns.scenario, where, plan_dir_ok=ns.command == "dryrun", doc=c.block.doc)
        elif ns.command in ("upload", "start"):
            assert os.path.normpath(ns.plan_dir) in _plan_out_dirs(c.block.doc), \
                f"{where}: {ns.plan_dir} is not written by a `convoy-mav plan --out` of {c.block.doc.name}"
        return
    if argv[0] in ("python", "python3") and argv[1:2] == ["-m"]:
        module, rest = argv[2], argv[3:]
        if module == "pytest":
            _check_pytest(rest, where)
            return
        if module == "venv":
            assert rest == [".venv"], where
            return
        assert module.startswith("convoy_mav"), f"{where}: python -m {module}: not this project's"
        assert importlib.util.find_spec(module) is not None, f"{where}: no module {module}"
        ns, passed_on = _module_parse(module, rest)
        if module in ("convoy_mav.lab.sitl_dryrun", "convoy_mav.lab.px4_dryrun"):
            _check_scenario(ns.scenario, where, plan_dir_ok=False, doc=c.block.doc)
            # the rest goes to `convoy-mav dryrun SCENARIO --connect ... REST`
            _cli_parse(["dryrun", ns.scenario, "--connect", "tcp:127.0.0.1:5760", *passed_on], where)
        else:
            assert not passed_on, f"{where}: not understood: {passed_on}"
        return
    if argv[0] in (".", "source"):
        assert argv[1:] == [".venv/bin/activate"], where
        return
    if argv[0] == "pip":
        assert argv[1:3] == ["install", "-e"] and len(argv) == 4, where
        m = re.fullmatch(r"\.(?:\[([a-z,]+)\])?", argv[3])
        assert m, f"{where}: pip install -e {argv[3]}"
        for extra in filter(None, (m.group(1) or "").split(",")):
            assert extra in PYPROJECT["project"]["optional-dependencies"], f"{where}: no extra {extra}"
        return
    if argv[0] == "kill":
        assert c.block.run and re.fullmatch(r"%\d+", argv[1]), f"{where}: kill only a job of a run block"
        return
    if argv[0] == "wait":
        assert c.block.run and len(argv) == 1, f"{where}: wait (for the jobs a run block stopped), no arguments"
        return
    if argv[0] == "ip":
        assert argv[1:] == ["link", "set", "lo", "up"], where
        return
    pytest.fail(f"{where}: {argv[0]}: a command this test does not know; teach it, or leave it out")


@pytest.mark.parametrize("doc", DOCS, ids=lambda d: str(d.relative_to(REPO)))
def test_every_command_parses(doc):
    cmds = commands(doc)
    for c in cmds:
        check_command(c)


@pytest.mark.parametrize("line", [
    "convoy-mav plan missions/default.toml --no-such-option",
    "convoy-mav plan missions/no_such.toml",
    "convoy-mav upload out/never-planned --connect udpout:127.0.0.1:14610",
    "python -m convoy_mav.link.soak --trials many",
    "python -m convoy_mav.lab.fidelity --no-such-option",
    "ARDUPLANE=/x python -m convoy_mav.lab.sitl_dryrun missions/default.toml --no-such-dryrun-option",
    "python -m convoy_mav.bench --quick",
    "python -m pytest -m nosuchmarker sitl_tests",
    "make docs",
])
def test_the_checker_refuses_a_wrong_command(line, tmp_path):
    doc = tmp_path / "README.md"
    doc.write_text(f"```sh\n{line}\n```\n")
    with pytest.raises((AssertionError, pytest.fail.Exception)):
        for c in commands(doc):
            check_command(c)


def test_the_readmes_beside_the_code_exist_and_are_linked():
    readme = (REPO / "README.md").read_text()
    for d in ("lab", "planner", "link", "control"):
        assert (REPO / "convoy_mav" / d / "README.md").is_file()
        assert f"](convoy_mav/{d}/README.md)" in readme
    assert len(readme.splitlines()) <= 220


def test_the_readme_runs_the_user_workflow():
    """README.md's run blocks, together: plan --out, sim, upload and start of that plan."""
    ran = [c for c in commands(REPO / "README.md") if c.block.run]
    sub = {c.argv[1] for c in ran if c.argv[0] == "convoy-mav"}
    assert {"plan", "sim", "upload", "start"} <= sub
    starts = [c for c in ran if c.argv[:2] == ("convoy-mav", "start")]
    assert all("--duration" in c.argv for c in starts), "start must stop by itself (--duration)"
    assert all(c.background for c in ran if c.argv[:2] == ("convoy-mav", "sim"))


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading."""
    h = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return h.replace(" ", "-")


@pytest.mark.parametrize("doc", DOCS, ids=lambda d: str(d.relative_to(REPO)))
def test_relative_links_resolve(doc):
    text = doc.read_text()
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if re.match(r"[a-z]+:", target):
            continue
        path, _, anchor = target.partition("#")
        dest = (doc.parent / path).resolve() if path else doc
        assert dest.exists(), f"{doc.relative_to(REPO)}: link {target}: no such file"
        if anchor:
            heads = re.findall(r"^#+ (.*)$", dest.read_text(), flags=re.M)
            assert anchor in {_slug(h) for h in heads}, f"{doc.relative_to(REPO)}: link {target}: no such heading"


# --- running ---------------------------------------------------------------------------------

def _free_udp_base(n: int) -> int:
    """A port BASE on 127.0.0.1 with BASE..BASE+n-1 free for UDP right now."""
    for _ in range(200):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            base = s.getsockname()[1]
        if base + n > 65535:
            continue
        socks = []
        try:
            for p in range(base, base + n):
                t = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(t)
                t.bind(("127.0.0.1", p))
            return base
        except OSError:
            continue
        finally:
            for t in socks:
                t.close()
    raise RuntimeError("no run of free UDP ports")


def substitute_ports(text: str, cmds: list[Command]) -> str:
    """The block with every port its `convoy-mav sim --port BASE` uses moved to free ones."""
    mapping: dict[int, int] = {}
    for c in cmds:
        if c.argv[:2] != ("convoy-mav", "sim"):
            continue
        ns = create_parser().parse_args(list(c.argv[1:]))
        n = 1 if ns.shared_port else ns.vehicles
        base = _free_udp_base(n)
        mapping.update({ns.port + i: base + i for i in range(n)})
    if not mapping:
        return text
    pat = re.compile(r"(?<=--port )(\d+)\b|(?<=:)(\d+)\b")
    return pat.sub(lambda m: str(mapping.get(int(m.group(0)), m.group(0))), text)


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
        return True
    except ProcessLookupError:
        return False


def _run_bash(script: str, cwd: Path, env: dict, timeout_s: float) -> tuple[subprocess.CompletedProcess, bool]:
    """bash -e -c SCRIPT in its own process group, output to a file (a background job keeps no
    pipe open). Returns the result and whether anything of the group was still running once
    bash had exited (2 s grace); the whole group is killed afterwards either way."""
    fd, name = tempfile.mkstemp(prefix="docs-bash-", suffix=".log")
    log = Path(name)
    with os.fdopen(fd, "w") as f:
        proc = subprocess.Popen(["bash", "-e", "-c", script], cwd=cwd, env=env, stdout=f,
                                stderr=subprocess.STDOUT, text=True, start_new_session=True)
    timed_out = False
    try:
        proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        timed_out = True
    finally:
        grace = time.monotonic() + (0.0 if timed_out else 2.0)
        while _group_alive(proc.pid) and time.monotonic() < grace:
            time.sleep(0.1)
        left_running = _group_alive(proc.pid)
        for sig in (signal.SIGTERM, signal.SIGKILL):
            if not _group_alive(proc.pid):
                break
            os.killpg(proc.pid, sig)
            time.sleep(1.0)
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        out = log.read_text()
        log.unlink()
    assert not timed_out, f"timed out after {timeout_s:.0f} s:\n{out[-4000:]}"
    deadline = time.monotonic() + 10.0  # nothing of the group is left (killed ones reaped by init)
    while _group_alive(proc.pid):
        assert time.monotonic() < deadline, "a process the block started is still running"
        time.sleep(0.2)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, ""), left_running


def _venv_env() -> dict:
    env = dict(os.environ)
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    return env


RUN_BLOCKS = [b for d in DOCS for b in blocks(d) if b.run]


@pytest.mark.timeout(RUN_TIMEOUT_S + 30)
@pytest.mark.parametrize("block", RUN_BLOCKS, ids=lambda b: b.id)
def test_run_block_runs_as_written(block, tmp_path):
    (tmp_path / "missions").symlink_to(REPO / "missions")
    cmds = [c for ln in lines(block) for c in _commands_of(block, ln, ln)]
    script = substitute_ports(block.text, cmds)
    t0 = time.monotonic()
    r, left_running = _run_bash(script, tmp_path, _venv_env(), RUN_TIMEOUT_S)
    took = time.monotonic() - t0
    assert r.returncode == 0, f"{block.id} exited {r.returncode} after {took:.0f} s:\n{script}\n---\n{r.stdout[-6000:]}"
    assert not left_running, f"{block.id} leaves a process running (stop what it starts, e.g. kill %1)"
    for c in cmds:
        if c.argv[:2] == ("convoy-mav", "upload"):
            assert "verified" in r.stdout, r.stdout[-4000:]      # (and bash -e: upload exited 0, all verified)
        if c.argv[:2] == ("convoy-mav", "start"):
            assert "entry spacing" in r.stdout, r.stdout[-4000:]


def test_a_block_that_fails_leaves_no_process_behind(tmp_path):
    """bash -e stops at the failing command; the fake vehicle it left running is killed with
    the process group (_run_bash asserts that nothing of the group is left)."""
    text = "convoy-mav sim --vehicles 2 --port 14610 &\nsleep 2\nfalse\nkill %1\n"
    block = Block(tmp_path / "README.md", 0, True, text)
    cmds = [c for ln in lines(block) for c in _commands_of(block, ln, ln)]
    script = substitute_ports(text, cmds)
    assert "14610" not in script
    t0 = time.monotonic()
    r, left_running = _run_bash(script, tmp_path, _venv_env(), 30)
    assert r.returncode != 0 and left_running and time.monotonic() - t0 < 20


def _sitl_var(c: Command) -> str:
    return next(v for v in SITL_VARS if v in c.env)


# one per README line (a line such as `PX4_SITL_DIR=... unshare -n bash -c '...'` runs whole)
SITL_CMDS = [pytest.param(c, marks=getattr(pytest.mark, SITL_VARS[_sitl_var(c)]), id=f"{c.block.id}: {c.line[:80]}")
             for c in {(c.block.id, c.line): c for c in ALL if set(c.env) & set(SITL_VARS)}.values()]


@pytest.mark.timeout(6 * 3600)
@pytest.mark.parametrize("cmd", SITL_CMDS)
def test_sitl_command_runs_when_its_sitl_is_given(cmd):
    var = _sitl_var(cmd)
    if not os.environ.get(var):
        pytest.skip(f"{var} is not set: this command needs that SITL")
    if os.geteuid() != 0:
        pytest.skip("the lab's SITL runs need root (private network namespace)")
    # the README's line, with the path it gives replaced by the environment's
    line = re.sub(rf"\b{var}=\S+", f"{var}={shlex.quote(os.environ[var])}", cmd.line)
    r, _ = _run_bash(line, REPO, _venv_env(), 6 * 3600 - 60)
    assert r.returncode == 0, f"{cmd.block.id}: {line}\n---\n{r.stdout[-6000:]}"
