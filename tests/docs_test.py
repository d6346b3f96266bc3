#!/usr/bin/python3
"""The documentation against the program:

- docs/scenarios.md is `gameplan schema --markdown`, docs/cli.md is `gameplan commands
  --markdown` and docs/python.md is `scripts/python_reference.py`, byte for byte (regenerate
  them with those commands);
- every command in a fenced block of README.md and docs/*.md (a line starting with `gameplan`,
  `build/gameplan` or `/usr/bin/python3`) runs from a copy of the project's layout and exits 0,
  or with the code its line's comment names (`# exit 1`); every fenced Python block that starts
  with `import gameplan` runs too.

    /usr/bin/python3 tests/docs_test.py SOURCE_DIR GAMEPLAN PYTHONPATH WORK
"""
import os
import re
import shutil
import subprocess
import sys

SOURCE, GAMEPLAN, PYTHONPATH, WORK = sys.argv[1:5]
failures = []


def generated(page, *args):
    with open(os.path.join(SOURCE, "docs", page), encoding="utf-8") as f:
        text = f.read()
    out = subprocess.run([GAMEPLAN, *args], capture_output=True, text=True, check=True).stdout
    if text != out:
        a, b = text.splitlines(), out.splitlines()
        line = next((i for i, (x, y) in enumerate(zip(a, b)) if x != y), min(len(a), len(b)))
        failures.append(f"docs/{page} differs from `gameplan {' '.join(args)}` at line {line + 1}: "
                        f"regenerate it with `build/gameplan {' '.join(args)} > docs/{page}`")


generated("scenarios.md", "schema", "--markdown")
generated("cli.md", "commands", "--markdown")
with open(os.path.join(SOURCE, "docs", "python.md"), encoding="utf-8") as f:
    python_page = f.read()
python_out = subprocess.run(["/usr/bin/python3", os.path.join(SOURCE, "scripts", "python_reference.py")],
                            capture_output=True, text=True, check=True,
                            env=dict(os.environ, PYTHONPATH=PYTHONPATH)).stdout
if python_page != python_out:
    failures.append("docs/python.md differs from scripts/python_reference.py: regenerate it with "
                    "`PYTHONPATH=build/python /usr/bin/python3 scripts/python_reference.py > docs/python.md`")

# The pages' fenced blocks.
pages = [os.path.join(SOURCE, "README.md")] + sorted(
    os.path.join(SOURCE, "docs", p) for p in os.listdir(os.path.join(SOURCE, "docs")) if p.endswith(".md"))
fence = re.compile(r"^```(\w*)\n(.*?)^```", re.S | re.M)
commands, scripts = [], []
for page in pages:
    with open(page, encoding="utf-8") as f:
        text = f.read()
    name = os.path.relpath(page, SOURCE)
    for lang, body in fence.findall(text):
        if lang in ("", "sh", "bash", "shell"):
            for line in body.splitlines():
                line = line.strip()
                if re.match(r"^(build/)?gameplan |^(PYTHONPATH=\S+ )?/usr/bin/python3 ", line):
                    commands.append((name, line))
        elif lang == "python" and body.lstrip().startswith("import gameplan"):
            scripts.append((name, body))

# Every relative link leads to a file, and every #anchor to a heading of it (GitHub's slugs).
def slug(heading):
    h = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return h.replace(" ", "-")


headings = {}
for page in pages:
    with open(page, encoding="utf-8") as f:
        headings[os.path.abspath(page)] = {slug(m) for m in re.findall(r"^#+ (.*)$", f.read(), re.M)}
for page in pages:
    with open(page, encoding="utf-8") as f:
        text = fence.sub("", f.read())
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if re.match(r"^[a-z]+://", target):
            continue
        path, _, anchor = target.partition("#")
        full = os.path.abspath(os.path.join(os.path.dirname(page), path)) if path else os.path.abspath(page)
        if not os.path.exists(full):
            failures.append(f"{os.path.relpath(page, SOURCE)}: the link {target} leads to no file")
        elif anchor and full.endswith(".md") and anchor not in headings.get(full, set()):
            failures.append(f"{os.path.relpath(page, SOURCE)}: the link {target} names no heading of {path or 'itself'}")

# A working folder shaped like the project: its examples, data and scripts, and build/gameplan.
shutil.rmtree(WORK, ignore_errors=True)
os.makedirs(os.path.join(WORK, "build"))
for d in ("examples", "data", "scripts"):
    os.symlink(os.path.join(SOURCE, d), os.path.join(WORK, d))
os.symlink(GAMEPLAN, os.path.join(WORK, "build", "gameplan"))
env = dict(os.environ, PYTHONPATH=PYTHONPATH, MPLBACKEND="Agg")

for page, line in commands:
    expected = 0
    m = re.search(r"#\s*exit (\d+)", line)
    if m:
        expected = int(m.group(1))
    command = line.split("#")[0].strip()
    command = re.sub(r"^gameplan ", "build/gameplan ", command)
    command = re.sub(r"^PYTHONPATH=\S+ ", "", command)
    r = subprocess.run(command, shell=True, cwd=WORK, env=env, capture_output=True, text=True, timeout=300)
    print(f"{page}: {command} -> exit {r.returncode}", flush=True)
    if r.returncode != expected:
        failures.append(f"{page}: `{command}` exited {r.returncode}, expected {expected}\n{r.stdout[-2000:]}"
                        f"\n{r.stderr[-2000:]}")

for page, body in scripts:
    r = subprocess.run(["/usr/bin/python3", "-c", body], cwd=WORK, env=env, capture_output=True, text=True,
                       timeout=300)
    print(f"{page}: a Python block -> exit {r.returncode}", flush=True)
    if r.returncode != 0:
        failures.append(f"{page}: the Python block starting {body.splitlines()[0]!r} failed\n{r.stderr[-2000:]}")

print(f"{len(commands)} commands and {len(scripts)} Python blocks run from {len(pages)} pages")
if failures:
    print("\n\n".join(failures), file=sys.stderr)
    sys.exit(1)
