"""The README and the docs say what is true (documentation that cannot silently rot):

* every ```python block of the README and of docs/*.md runs as written;
* every command of the README's ```bash blocks runs verbatim, as a user would run it on a fresh
  clone after ``make demo``;
* every figure the README gives for a shipped policy is the one its model card gives;
* the README's Layout names every file of the package, the scripts and the models.
"""

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
CARDS = sorted((REPO / "tipcue/policies/trained").glob("*.md"))
# A specialist's card: trained on one constellation ("| env trained on | ring, S = 6, ..."); the
# others (the generalist's: a mixture) give one evaluation per constellation instead.
SPECIALISTS = [c for c in CARDS if re.search(r"^\| env trained on \| (ring|string), S = \d+,", c.read_text(), re.M)]
# A scenario fine-tune's card (train/model_card.py finetune): one evaluation per constellation under its condition.
FINETUNES = [c for c in CARDS if "fine-tuned on the flight-like condition" in c.read_text()]
GENERALISTS = [c for c in CARDS if c not in SPECIALISTS and c not in FINETUNES]
DOC_PAGES = [README, *sorted((REPO / "docs").glob("*.md"))]


def fenced_blocks(text: str, language: str) -> list[str]:
    return re.findall(rf"^```{language}\n(.*?)^```", text, re.S | re.M)


def _python_block_params():
    params = []
    for page in DOC_PAGES:
        for i, block in enumerate(fenced_blocks(page.read_text(), "python")):
            name = f"{page.relative_to(REPO)}#{i}"
            # The README's few snippets are short (the fast tier); the docs pages' recipes play
            # episodes, train, benchmark and render, each for seconds.
            marks = () if page == README else (pytest.mark.slow,)
            params.append(pytest.param(name, block, id=name, marks=marks))
    return params


@pytest.mark.parametrize("name, block", _python_block_params())
def test_python_block_runs(name, block, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # examples may write files (renders/, out/, videos/)
    exec(compile(block, name, "exec"), {"__name__": "__readme__"})


def test_readme_has_examples():
    assert len(fenced_blocks(README.read_text(), "python")) >= 3
    assert len(fenced_blocks(README.read_text(), "bash")) >= 4


# --- the shipped policies' figures: README against the model cards ------------------------------

def _cells(row: str) -> list[str]:
    return [c.strip().replace("*", "").strip() for c in row.strip().strip("|").split("|")]


def card_figures(card: Path) -> dict:
    """The figures a model card gives, read from its evaluation table and its own lines."""
    name = card.stem
    text = card.read_text()
    heading = re.search(r"^## Evaluation \((\d+) held-out", text, re.M)
    assert heading, f"{card.name}: no '## Evaluation (N held-out ...' heading"
    rows = [_cells(r) for r in text[heading.end():].splitlines() if r.startswith("|")]
    own = [r for r in rows if re.match(rf"{re.escape(name)}( |$)", r[0])]
    greedy = [r for r in rows if r[0].startswith("greedy")]
    clone = [r for r in rows if r[0].startswith("behaviour clone of greedy")]
    assert len(own) == 1 and len(greedy) == 1 and len(clone) == 1, f"{card.name}: evaluation rows not found"
    share = re.search(r"^Share of greedy: \*\*([\d.]+) %\*\*", text, re.M)
    assert share, f"{card.name}: no 'Share of greedy: **X %**' line"
    env = re.search(r"^\| env trained on \| (ring|string), S = (\d+),", text, re.M)
    assert env, f"{card.name}: no 'env trained on' row"
    figures = {
        "trained on": f"{env[1]}-{env[2]}",
        "held-out episodes": heading[1],
        "reward (mean ± std)": own[0][1],
        "greedy": greedy[0][1],
        "share of greedy": own[0][2],
        "paired difference (± s.e.)": own[0][3],
        "episodes better": own[0][4],
        "the clone's share": clone[0][2],
    }
    assert figures["share of greedy"] == f"{share[1]} %", f"{card.name}: its table and its share line disagree"
    return figures


def readme_policy_table() -> dict[str, dict]:
    lines = README.read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("| policy | trained on |"))
    header = _cells(lines[start])
    table = {}
    for row in lines[start + 2:]:
        if not row.startswith("|"):
            break
        cells = _cells(row)
        name = re.search(r"`([^`]+)`", cells[0])[1]
        table[name] = dict(zip(header[1:], cells[1:]))
    return table


def test_readme_policy_table_is_the_model_cards():
    table = readme_policy_table()
    assert sorted(table) == sorted(c.stem for c in SPECIALISTS), "the README's table and the specialists' cards differ"
    for card in SPECIALISTS:
        assert table[card.stem] == card_figures(card), f"README row of {card.stem} differs from {card.name}"


def generalist_card_rows(card: Path) -> dict[str, list[str]]:
    """A generalist's card's evaluation table: constellation -> its cells (the policy's mean ± std,
    share of greedy, paired difference, better, the specialist's share, the difference to it, better)."""
    text = card.read_text()
    heading = re.search(r"^## Evaluation \((\d+) held-out [^)]*per constellation", text, re.M)
    assert heading, f"{card.name}: no '## Evaluation (N held-out ... per constellation ...' heading"
    after = text[heading.end():].splitlines()
    first = next(i for i, line in enumerate(after) if line.startswith("|"))
    rows = []
    for line in after[first + 2:]:  # the first table after the heading, past its header
        if not line.startswith("|"):
            break
        rows.append(_cells(line))
    return {r[0]: r[1:] for r in rows}


def test_readme_generalist_table_is_its_card():
    """The README's table of each generalist (its heading row names it) gives its card's figures."""
    assert GENERALISTS, "no generalist card shipped"
    lines = README.read_text().splitlines()
    for card in GENERALISTS:
        name = card.stem
        start = next(i for i, line in enumerate(lines) if line.startswith(f"| constellation | `{name}`: share of greedy |"))
        rows = {}
        for row in lines[start + 2:]:
            if not row.startswith("|"):
                break
            cells = _cells(row)
            rows[cells[0]] = cells[1:]
        card_rows = generalist_card_rows(card)
        assert sorted(rows) == sorted(card_rows), f"README's {name} table and its card name different constellations"
        for constellation, (_, share, diff, better, specialist, vs, vs_better) in card_rows.items():
            want = [share, f"{diff}, better {better}", specialist, f"{vs.split(' (')[0]}, better {vs_better}"]
            got = rows[constellation]
            assert got == want, f"README's {name} row {constellation} differs from {card.name}: {got} != {want}"


def finetune_card_shares(card: Path) -> dict:
    """``{"Ring-6": (its share, ring6's share), "String-6": ...}`` of a scenario fine-tune's card."""
    out, section = {}, None
    for line in card.read_text().splitlines():
        m = re.match(r"^## (\S+) under ", line)
        if m:
            section = m.group(1)
        elif section and line.startswith("| **"):
            mine = _cells(line)[2]
        elif section and line.startswith("| `ring6`"):
            out[section] = (mine, _cells(line)[2])
    return out


def test_readme_finetune_table_is_their_cards():
    """The README's table of the scenario fine-tunes gives each card's held-out shares (and ring6's)."""
    assert FINETUNES, "no scenario fine-tune shipped"
    rows = {}
    for line in README.read_text().splitlines():
        m = re.match(r"^\| \[`(ring6-[a-z-]+)`\]\(tipcue/policies/trained/", line)
        if m and m.group(1) != "ring6-mlp":  # the former ring6, in the specialists' table
            rows[m.group(1)] = _cells(line)[2:]
    assert sorted(rows) == sorted(c.stem for c in FINETUNES), "README's fine-tune table and the shipped cards differ"
    for card in FINETUNES:
        shares = finetune_card_shares(card)
        want = [f"{shares[c][0]} ({shares[c][1]})" for c in ("Ring-6", "String-6")]  # _cells drops the bold
        assert rows[card.stem] == want, f"README's {card.stem} row differs from its card: {rows[card.stem]} != {want}"


def test_readme_policy_shares_are_the_model_cards():
    """Each 'X %' the README's prose attaches to a shipped policy's name is that policy's share of
    greedy on its card (a name, then no digit, then the figure)."""
    shares = {card.stem: card_figures(card)["share of greedy"] for card in SPECIALISTS}
    names = "|".join(re.escape(n) for n in sorted(shares, key=len, reverse=True))
    mentions = re.findall(rf"`({names})`[^`\d\n|]{{0,40}}?(\d{{2,3}}\.\d) ?%", README.read_text())
    assert len(mentions) >= 4, "the Status paragraph should quote the paper policies' shares"
    for name, pct in mentions:
        assert f"{pct} %" == shares[name], f"README quotes {name} at {pct} %, its card at {shares[name]}"


# --- the README's commands, verbatim, in a fresh copy of the repository -------------------------

# The Quick start's own commands are the harness this test runs in (make demo builds the venv that
# the copy links to, make test / test-fast run this test, make docs has its own test): left out.
HARNESS = re.compile(r"^\s*make (demo|test|test-fast|docs)\b")


def _readme_bash_blocks() -> list:
    params = []
    for i, block in enumerate(fenced_blocks(README.read_text(), "bash")):
        kept = "\n".join(line for line in block.splitlines() if not HARNESS.match(line))
        commands = [line for line in kept.splitlines() if line.strip() and not line.lstrip().startswith("#")]
        if commands:
            params.append(pytest.param(kept, id=f"bash-{i}"))
    return params


def _git_files() -> list[str]:
    """Tracked files and untracked, not ignored ones: a clone of the working tree as it is."""
    out = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                         cwd=REPO, capture_output=True, check=True).stdout
    return sorted({p for p in out.decode().split("\0") if p})


def _needs_git_checkout():
    if not (REPO / ".git").exists() or shutil.which("git") is None:
        pytest.skip("needs the git checkout (its file list is the clone's)")
    if not (REPO / ".venv/bin/activate").exists():
        pytest.skip("needs the .venv that `make demo` builds")


@pytest.fixture(scope="module")
def fresh_clone(tmp_path_factory) -> Path:
    """A fresh clone after `make demo`: the repository's files (working-tree versions, mtimes kept)
    in an empty folder, `make demo`'s venv, and the compiled kernels' cache that the demo leaves
    beside the sources (numba's `__pycache__/*.nbi, *.nbc`; numba checks each against its source's
    mtime and size, so a stale one is recompiled, not used)."""
    _needs_git_checkout()
    clone = tmp_path_factory.mktemp("clone")
    for rel in _git_files():
        src = REPO / rel
        if src.is_file():  # a tracked file deleted in the working tree is not in a fresh clone either
            (clone / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, clone / rel)
    for cached in (REPO / "tipcue").rglob("__pycache__/*.nb[ic]"):
        (clone / cached.relative_to(REPO)).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(cached, clone / cached.relative_to(REPO))
    (clone / ".venv").symlink_to(REPO / ".venv")
    return clone


def _plain_shell_env() -> dict:
    """A user's shell outside the venv: no venv on PATH, no Python variables (so that a block that
    forgets `source .venv/bin/activate` fails here as it would for them)."""
    venv_bins = {str(REPO / ".venv/bin"), str(Path(sys.prefix) / "bin")}
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONPATH", "PYTHONHOME")}
    env["PATH"] = os.pathsep.join(p for p in env.get("PATH", "").split(os.pathsep) if p not in venv_bins)
    return env


@pytest.mark.slow
@pytest.mark.parametrize("block", _readme_bash_blocks())
def test_readme_bash_block_runs_verbatim(block, fresh_clone):
    script = fresh_clone / "readme_block.sh"
    script.write_text(block + "\n")
    done = subprocess.run(["bash", "-e", str(script)], cwd=fresh_clone, env=_plain_shell_env(),
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, f"README block failed (exit {done.returncode}):\n{block}\n--- output:\n" + (
        done.stdout + done.stderr)[-4000:]


def test_readme_commands_name_the_venv():
    """Outside the venv, bare `python`/`tipcue` is not tipcue's: every block activates it first."""
    for param in _readme_bash_blocks():
        block = param.values[0]
        first = next(line for line in block.splitlines() if line.strip() and not line.startswith("#"))
        assert first.strip() == "source .venv/bin/activate", f"README bash block starts without the venv:\n{block}"


# --- the Layout ------------------------------------------------------------------------------------

def test_readme_layout_names_every_file():
    _needs_git_checkout()
    text = README.read_text()
    layout = fenced_blocks(text[text.index("## Layout"):], "text")[0]
    missing = []
    for rel in _git_files():
        if not (REPO / rel).is_file():
            continue
        top, _, rest = rel.partition("/")
        if top not in layout:
            missing.append(rel)
        elif top in ("tipcue", "bench", "train", "models") and not rel.startswith("tipcue/policies/trained/"):
            base = Path(rel).name
            if base == "__init__.py" and rel != "tipcue/__init__.py":
                continue
            if base not in layout:
                missing.append(rel)
    assert not missing, f"README's Layout omits {missing}"
