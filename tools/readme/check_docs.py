"""Keeps the README and docs/ true: every link resolves, every fenced command parses, and the
README's first table is what ./scripts/eval.sh prints.

    .venv/bin/python tools/readme/check_docs.py [--first-run OUTPUT]

Commands of the project's own programs (grid-eval, grid-agent, the examples, the Python entry
points) are run with `--help` appended: the program must accept every argument before it (clap
checks names and values as it reads them) and, for Python, list every flag the command uses.
Other commands (curl, docker, ray, pip, ...) are checked by `bash -n` only, and listed as such.
With --first-run, OUTPUT is what eval.sh printed; its summary table (less the wall times) and its
plain sentences must appear in the README as they are.
Needs the debug build (`cargo test --workspace` makes it) and .venv.
"""

import argparse
import ast
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DEBUG = ROOT / "target" / "debug"
PYTHON = ROOT / ".venv" / "bin" / "python"
OPERATORS = {"&&", "||", "|", ";", "&", "(", ")"}
REDIRECTS = {">", ">>", "<", "2>", "2>&1"}


def documents():
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def fenced_blocks(text, lang):
    return re.findall(rf"^```{lang}\n(.*?)^```", text, flags=re.M | re.S)


def slug(heading):
    """GitHub's anchor for a heading: lower case, punctuation dropped, spaces to hyphens."""
    s = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return s.replace(" ", "-")


def check_links(doc):
    errors = []
    text = doc.read_text()
    anchors = {slug(h) for h in re.findall(r"^#+ (.*)$", text, flags=re.M)}
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if re.match(r"[a-z]+://", target):
            continue
        path, _, anchor = target.partition("#")
        if path:
            if not (doc.parent / path).exists():
                errors.append(f"{doc.relative_to(ROOT)}: link to {target}: no such file")
        elif anchor not in anchors:
            errors.append(f"{doc.relative_to(ROOT)}: link to #{anchor}: no such heading")
    return errors


def simple_commands(block):
    """The simple commands of a shell block: continuations joined, comments dropped, split at
    operators, redirections removed; command substitutions stand in as one word."""
    text = block.replace("\\\n", " ")
    text = re.sub(r"\$\([^)]*\)", "1", text)  # a number stands for any substitution: --pid $(pgrep ...)
    for line in text.splitlines():
        lexer = shlex.shlex(line, posix=True, punctuation_chars=True)
        lexer.commenters = "#"
        lexer.whitespace_split = True
        words, cmd, skip = list(lexer), [], False
        for w in words + [";"]:
            if skip:
                skip = False
            elif w in REDIRECTS:
                skip = True
            elif w in OPERATORS:
                if cmd:
                    yield cmd
                cmd = []
            else:
                cmd.append(w)


def program_of(cmd):
    """(argv to run with --help, whether to check flags against the help text), or None when the
    command is not one of the project's programs."""
    while cmd and re.match(r"^[A-Z_]+=", cmd[0]):
        cmd = cmd[1:]
    if not cmd:
        return None
    head, rest = cmd[0], cmd[1:]
    if head == "cargo" and rest[:1] == ["run"]:
        args = rest[rest.index("--") + 1 :] if "--" in rest else []
        opts = rest[: rest.index("--")] if "--" in rest else rest
        package = opts[opts.index("-p") + 1] if "-p" in opts else None
        if "--example" in opts:
            return [str(DEBUG / "examples" / opts[opts.index("--example") + 1]), *args], False
        binary = {"grid-eval": "grid-eval", "server": "grid-agent"}.get(package)
        return ([str(DEBUG / binary), *args], False) if binary else None
    name = Path(head).name
    if name in ("grid-eval", "grid-agent"):
        return [str(DEBUG / name), *rest], False
    if head == "./scripts/eval.sh" and rest:
        return [str(DEBUG / "grid-eval"), *rest], False
    if head in (".venv/bin/python", "python") and rest:
        if rest[0] == "-m" and len(rest) > 1 and rest[1].split(".")[0] in ("train", "tools"):
            return [str(PYTHON), *rest], True
        if rest[0].endswith(".py") and (ROOT / rest[0]).exists():
            return [str(PYTHON), *rest], True
    return None


def check_command(argv, flags_in_help, where):
    if Path(argv[0]).name == "powerflow":  # a plain example without flags: run it
        run = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=300)
        return [] if run.returncode == 0 else [f"{where}: {' '.join(argv)}: exit {run.returncode}: {run.stderr.strip()[-300:]}"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    run = subprocess.run([*argv, "--help"], cwd=ROOT, capture_output=True, text=True, timeout=300, env=env)
    if run.returncode != 0:
        return [f"{where}: {' '.join(argv[1:])}: refused: {(run.stderr or run.stdout).strip()[-400:]}"]
    if flags_in_help:
        missing = [a.split("=")[0] for a in argv if a.startswith("--") and a.split("=")[0] not in run.stdout]
        if missing:
            return [f"{where}: {' '.join(argv[1:])}: unknown flags {missing}"]
    return []


def check_commands(doc, report):
    errors = []
    text = doc.read_text()
    for block in fenced_blocks(text, "bash"):
        syntax = subprocess.run(["bash", "-n"], input=block, capture_output=True, text=True)
        if syntax.returncode != 0:
            errors.append(f"{doc.relative_to(ROOT)}: bash syntax: {syntax.stderr.strip()}")
            continue
        for cmd in simple_commands(block):
            found = program_of(cmd)
            where = f"{doc.relative_to(ROOT)}"
            if found is None:
                report["syntax only"].add(" ".join(cmd[:2]))
                continue
            argv, flags = found
            errors += check_command(argv, flags, where)
            report["parsed"] += 1
    for block in fenced_blocks(text, "python"):
        try:
            ast.parse(block)
        except SyntaxError as e:
            errors.append(f"{doc.relative_to(ROOT)}: python block: {e}")
    return errors


def check_first_run(output):
    """The summary table (agent, score, survival) and the plain sentences of eval.sh's output, in
    the README as printed."""
    readme = (ROOT / "README.md").read_text()
    lines = Path(output).read_text().splitlines()
    errors = []
    try:
        start = max(i for i, line in enumerate(lines) if line.split() == ["agent", "mean", "score", "survival", "%", "wall", "s"])
    except ValueError:
        return [f"{output}: no summary table"]
    rows = []
    for line in lines[start + 1 :]:
        if not line.strip():
            break
        agent, score, survival, _wall = line.split()
        rows.append((agent, score, survival))
    sentences = [line for line in lines if re.match(r"^[a-z-]+: kept the grid up for ", line)]
    table = set(re.findall(r"^\| `?([a-z-]+)`? \| (-?[\d.]+) \| ([\d.]+) \|$", readme, flags=re.M))
    for row in rows:
        if row not in table:
            errors.append(f"README.md: the first table lacks the row {row} that eval.sh printed")
    for s in sentences:
        if s not in readme:
            errors.append(f"README.md: eval.sh printed a sentence the README does not carry:\n  {s}")
    if not rows or len(sentences) != len(rows):
        errors.append(f"{output}: expected one sentence per agent ({len(rows)} agents, {len(sentences)} sentences)")
    return errors


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--first-run", help="what ./scripts/eval.sh printed")
    args = ap.parse_args()
    report = {"parsed": 0, "syntax only": set()}
    errors = []
    for doc in documents():
        errors += check_links(doc)
        errors += check_commands(doc, report)
    if args.first_run:
        errors += check_first_run(args.first_run)
    print(f"docs: {len(documents())} files, {report['parsed']} commands parsed by their programs")
    print("docs: checked by bash -n only: " + ", ".join(sorted(report["syntax only"])), flush=True)
    for e in errors:
        print("error: " + e, file=sys.stderr)
    sys.exit(1 if errors else 0)


if __name__ == "__main__":
    main()
