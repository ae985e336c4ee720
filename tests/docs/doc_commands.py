"""The command lines README.md and docs/*.md show in their shell blocks, and the concrete runs that exercise
each one (short durations, loopback, a sandbox directory).

A documented line is either *literal* (no placeholder: it runs as written, with ``--duration`` capped) or a
*synopsis* (``[--opt X]``, ``a|b``, ``FILE``, ``...``), which :data:`EXPANSIONS` maps to the group of concrete
runs that exercise it. :func:`plan` fails on a synopsis without an expansion, on an expansion whose line is no
longer in the docs, and on an option or alternative of a synopsis that no run of its group uses.
"""

from __future__ import annotations

import re
import shlex
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DOCS = ("README.md", *sorted(str(p.relative_to(ROOT)) for p in (ROOT / "docs").glob("*.md")))
#: fenced block languages that hold shell commands (an indented block always may)
SHELL_LANGS = {"", "sh", "bash", "console", "shell"}
#: the longest session a doc-test run lasts, s
SHORT_S = 0.5


@dataclass
class DocLine:
    """One documented command: where it is, its text (continuations joined, comment dropped), the output the
    doc shows under a ``$ `` line."""

    source: str
    line: int
    text: str
    expected_output: list[str] = field(default_factory=list)

    @property
    def where(self) -> str:
        return f"{self.source}:{self.line}"


@dataclass
class Step:
    """One concrete run: ``argv`` after ``exoframe``; ``kind`` ``call`` (in the runner's process), ``serve``
    (a server until SIGINT: started, its ``ready`` text awaited, interrupted) or ``pair`` (with the next step,
    two processes at once); accepted exit codes; text the output must hold."""

    argv: list[str]
    rc: tuple[int, ...] = (0,)
    kind: str = "call"
    ready: str = ""
    expect: list[str] = field(default_factory=list)


def _strip_comment(text: str) -> str:
    out, quote = [], None
    for i, ch in enumerate(text):
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (i == 0 or text[i - 1].isspace()):
            break
        out.append(ch)
    return "".join(out).rstrip()


def _blocks(text: str):
    """(first line number, lines) of each shell block: fenced with a shell language, or indented by 4."""
    lines = text.split("\n")
    i, prev_blank = 0, True
    while i < len(lines):
        m = re.match(r"^```(\w*)\s*$", lines[i])
        if m:
            j = i + 1
            while j < len(lines) and not lines[j].startswith("```"):
                j += 1
            if m.group(1) in SHELL_LANGS:
                yield i + 2, lines[i + 1:j]
            i, prev_blank = j + 1, False
            continue
        if lines[i].startswith("    ") and prev_blank:
            j = i
            while j < len(lines) and (lines[j].startswith("    ") or not lines[j].strip()):
                j += 1
            yield i + 1, [ln[4:] for ln in lines[i:j]]
            i, prev_blank = j, False
            continue
        prev_blank = not lines[i].strip() or lines[i].startswith("#")  # a heading ends its line, as a blank does
        i += 1


def extract(path: Path, source: str | None = None) -> list[DocLine]:
    """Every ``exoframe ...`` and ``make ...`` line of the shell blocks of ``path``."""
    source = source or path.name
    found: list[DocLine] = []
    for first, block in _blocks(path.read_text()):
        current: DocLine | None = None
        for k, raw in enumerate(block):
            body = raw.strip()
            dollar = body.startswith("$ ")
            cmd = body[2:] if dollar else body
            if re.match(r"^(exoframe|make)( |$)", cmd) and (dollar or raw == raw.lstrip()):
                current = DocLine(source, first + k, _strip_comment(cmd))
                current.dollar = dollar  # type: ignore[attr-defined]
                found.append(current)
            elif current is not None and raw.startswith(" ") and body.startswith("["):
                current.text += " " + _strip_comment(body)  # a synopsis continued on the next line
            elif current is not None and getattr(current, "dollar", False) and body and not dollar:
                current.expected_output.append(body)  # what the doc shows the command printing
            elif not body.startswith("#"):
                current = None
    return found


def all_doc_lines() -> list[DocLine]:
    """The documented command lines of README.md and docs/*.md."""
    out = []
    for rel in DOCS:
        out += extract(ROOT / rel, rel)
    return out


def normalise(text: str) -> str:
    return " ".join(text.split())


def is_synopsis(text: str) -> bool:
    """A line with a placeholder: brackets, alternatives, an ellipsis or an UPPER-CASE metavariable."""
    body = text.split(" ", 1)[1] if " " in text else ""
    if "[" in body or "..." in body or re.search(r"(?<![\w/.'\"-])\w+\|\w+", body):
        return True
    return bool(re.search(r"(^|\s)[A-Z][A-Z_]+(\s|$)", body))


def covered_words(text: str) -> set[str]:
    """The options (``--x``) and the alternatives (``a|b|c``, ``--a/--b``) a synopsis names."""
    words = set(re.findall(r"(?<![\w-])--[a-z][\w-]*", text))
    for tok in re.findall(r"[\w-]+(?:\|[\w-]+)+", text):
        words.update(tok.split("|"))
    return words


def shorten(argv: list[str]) -> list[str]:
    """A literal line's argv for the doc-test: ``--duration`` capped at :data:`SHORT_S`, a bare ``--view``
    on any free port, a live view bound to loopback."""
    out = list(argv)
    for i, a in enumerate(out[:-1]):
        if a == "--duration":
            out[i + 1] = str(min(float(out[i + 1]), SHORT_S))
    if "--view" in out:
        i = out.index("--view")
        if i + 1 >= len(out) or out[i + 1].startswith("-"):
            out.insert(i + 1, "0")
    return out


def _c(text: str, **kw) -> Step:
    return Step(shlex.split(text), **kw)


REC = "runs/demo/run.mcap"
#: the synopses and the lines that need a sandbox (ports, servers), each with the runs that exercise it; the
#: key is the documented line, normalised; the value a group name in GROUPS
EXPANSIONS = {
    "make demo": "make-demo",
    "exoframe run [--profile P] [--master M] [--slave S] [--mapping X] [--feedback F] [--scene wall] "
    "[--duration S] [--rate HZ] [--clock sim|real] [--spin-us US] [--out DIR] [--realtime auto|require|off] "
    "[--realtime-priority N] [--loop-cpu N] [--side-cpus LIST] [--no-mlock]": "run",
    "exoframe doctor [--json] [--paced-s S]": "doctor",
    "exoframe calibrate dynamics --device aimech-sim --device-seed 3 --out runs/devcal [--profile NAME] [--json]":
        "calibrate",
    "exoframe run --role master|slave --link zenoh --listen/--connect ENDPOINT --session NAME": "network",
    "exoframe run --role slave --link zenoh --listen 0.0.0.0:7447 --session lab1 --link-config slave.toml":
        "network",
    "exoframe run --role master --link zenoh --connect robot-pc:7447 --session lab1 --link-config master.toml":
        "network",
    "exoframe plugins [--json] [--check]": "plugins",
    "exoframe profile new NAME | show NAME | list | validate PATH...": "profile",
    "exoframe bench [--repeat N] [--json]": "bench",
    "exoframe bench --cli [--cli-rounds N] [--json]": "bench-cli",
    "exoframe experiment figure8|gravity|ablation|contact|stability|faults [--json] [--out DIR]": "experiments",
    "exoframe exo urdf|fk|gravity ...": "exo",
    "exoframe exo urdf --upper-arm-mm 339 --forearm-mm 256 -o exo.urdf [--fix-passive]": "exo",
    "exoframe exo fk --profile demo --q=0.35,0.15,0,1.4,0,0,0 [--deg] [--passive ...] --json": "exo",
    "exoframe exo gravity --upper-arm-mm 339 --forearm-mm 256 --q=... --json": "exo",
    "exoframe experiment gravity --profile demo --out runs/gravity": "experiments",
    "exoframe calibrate arm-length|repeatability|dynamics ...": "calibrate",
    "exoframe calibrate arm-length --data upper.csv --segment upper --profile NAME [--json]": "calibrate",
    "exoframe calibrate repeatability --data wearings.csv [--bound-mm 2.5] [--json]": "calibrate",
    "exoframe aimech scan|info|enable|disable|zero|monitor|set-id|load ...": "aimech",
    "exoframe link make-certs DIR | check FILE | bench [--n N]": "link",
    "exoframe record info FILE | export FILE --csv OUT | recover FILE -o OUT": "record",
    "exoframe replay FILE [--slave S --mapping M --feedback F] [--out DIR]": "replay",
    "exoframe replay runs/demo/run.mcap [--slave S --mapping M --feedback F] [--out DIR]": "replay",
    "exoframe view FILE [--port PORT]": "view",
    "exoframe view runs/demo/run.mcap": "view",
    "exoframe view runs/demo/run.mcap --port 0": "view",
    "exoframe run --profile profiles/demo.toml --clock real --duration 60 --view": "live-view",
    "exoframe run ... --view 0": "live-view",
    "exoframe run ... --view 8081 --view-host 0.0.0.0": "live-view",
}
#: documented lines no doc-test runs, and why
NOT_RUN = {"make test": "the test suite itself, which runs this doc-test"}
Q = "--q=0.35,0.15,0,1.4,0,0,0"
AIMECH = "--profile profiles/aimech-sim.toml --simulate"
#: the concrete runs of each group, in order (the sandbox holds runs/demo after make-demo, which runs first)
GROUPS: dict[str, list[Step]] = {
    "make-demo": [],  # filled from the Makefile's recipe by plan()
    "run": [
        _c("run --profile profiles/demo.toml --master sim-exo --slave pybullet --mapping scaled-pose "
           "--feedback force-blend --scene wall --duration 0.5 --rate 250 --clock sim --out runs/a --quiet"),
        _c("run --clock real --duration 0.3 --spin-us 0 --realtime off --out runs/b --quiet --no-record"),
        _c("run --clock real --duration 0.3 --realtime auto --realtime-priority 10 --out runs/c --quiet "
           "--no-record"),
        _c("run --clock real --duration 0.3 --realtime require --out runs/d --quiet --no-record", rc=(0, 2)),
        _c("run --clock real --duration 0.3 --loop-cpu 1 --side-cpus 0 --no-mlock --out runs/e --quiet --no-record"),
    ],
    "doctor": [_c("doctor"), _c("doctor --json --paced-s 0.2")],
    "network": [
        _c("link make-certs netcerts"),
        _c("run --role slave --link zenoh --listen tls/127.0.0.1:{port} --session lab1 --link-config "
           "netcerts/slave.toml --duration 1 --out runs/net-slave --quiet --peer-timeout 30", kind="pair"),
        _c("run --role master --link zenoh --connect tls/127.0.0.1:{port} --session lab1 --link-config "
           "netcerts/master.toml --duration 1 --out runs/net-master --quiet --peer-timeout 30", kind="pair"),
    ],
    "plugins": [_c("plugins"), _c("plugins --json --check")],
    "profile": [_c("profile new ana"), _c("profile show ana"), _c("profile list", expect=["ana", "demo"]),
                _c("profile validate profiles/demo.toml profiles/aimech-sim.toml")],
    "bench": [_c("bench --repeat 1 --json --ticks 200 --paced-seconds 0.2 --paced-wait hybrid --subsystem-n 20 "
                 "--only exo")],
    "bench-cli": [_c("bench --cli --cli-rounds 1 --cli-duration 0.3 --json")],
    "experiments": [
        _c("experiment figure8 --duration 0.5 --json --out runs/f8"),
        _c("experiment gravity --profile demo --duration 0.5 --out runs/gravity"),
        _c("experiment ablation --duration 0.5 --json"),
        _c("experiment contact --duration 0.3 --out runs/contact --json"),
        _c("experiment stability --strategies C1 --laws elastic --stiffness 1e5 --delays 0 --duration 0.3 --json"),
        _c("experiment faults --only link_loss --json"),
    ],
    "exo": [
        _c("exo urdf --upper-arm-mm 339 --forearm-mm 256 -o exo.urdf"),
        _c("exo urdf --upper-arm-mm 339 --forearm-mm 256 -o exo_fixed.urdf --fix-passive"),
        _c(f"exo fk --profile demo {Q} --json"),
        _c("exo fk --profile demo --q=20,10,0,80,0,0,0 --deg --passive=0,0,0,0,0,0 --json"),
        _c(f"exo gravity --upper-arm-mm 339 --forearm-mm 256 {Q} --json"),
    ],
    "calibrate": [
        _c("profile new calib-ana"),
        _c("calibrate arm-length --data upper.csv --segment upper --profile calib-ana --json --no-plot"),
        _c("calibrate arm-length --data upper.csv --segment upper --profile calib-ana"),
        _c("calibrate repeatability --data wearings.csv --bound-mm 2.5 --json --no-plot"),
        _c("calibrate dynamics --device aimech-sim --device-seed 3 --out runs/devcal --profile calib-ana --json "
           "--train-poses 4"),
    ],
    "aimech": [
        _c(f"aimech scan {AIMECH}"),
        _c(f"aimech info {AIMECH} elbow_flexion"),
        _c(f"aimech enable {AIMECH} elbow_flexion --seconds 0.2"),
        _c(f"aimech disable {AIMECH} all"),
        _c(f"aimech zero {AIMECH} elbow_flexion"),
        _c(f"aimech monitor {AIMECH} --seconds 0.3"),
        _c(f"aimech set-id {AIMECH} elbow_flexion 9"),
        _c(f"aimech load {AIMECH}"),
    ],
    "link": [_c("link make-certs certs"), _c("link check certs/slave.toml"), _c("link bench --n 30")],
    "record": [_c(f"record info {REC}"), _c(f"record export {REC} --csv out.csv"),
               _c(f"record recover {REC} -o recovered-list.mcap")],
    "replay": [_c(f"replay {REC} --slave pybullet --mapping scaled-pose --feedback force-reflection --out runs/rp2 "
                  "--quiet", expect=["replaying runs/demo/run.mcap",
                                     f"ticks, {SHORT_S:g} s at 500 Hz) into pybullet"])],
    "view": [_c(f"view {REC} --port 0", kind="serve", ready="view: http://127.0.0.1:")],
    "live-view": [
        _c("run --profile profiles/demo.toml --clock real --duration 0.5 --view 0 --out runs/lv1 --quiet "
           "--no-record"),
        _c("run --clock real --duration 0.3 --view 0 --view-host 127.0.0.1 --out runs/lv2 --quiet --no-record"),
    ],
}


def makefile_recipe(target: str) -> list[list[str]]:
    """The exoframe argv of each of ``make TARGET``'s recipe lines (``$(VENV)/bin/exoframe ...``), in order."""
    text = (ROOT / "Makefile").read_text()
    m = re.search(rf"^{re.escape(target)}:.*\n((?:\t.*\n)+)", text, re.M)
    if not m:
        raise AssertionError(f"Makefile has no target {target!r}")
    runs = [words[1:] for words in (shlex.split(line.strip()) for line in m.group(1).splitlines())
            if words and words[0].endswith("/exoframe")]
    if not runs:
        raise AssertionError(f"make {target}: no exoframe command in its recipe")
    return runs


def plan(lines: list[DocLine], expansions: dict = EXPANSIONS, groups: dict = GROUPS,
         check_stale: bool = False) -> tuple[list, list[str]]:
    """(runs, problems): the ordered (label, steps) to run for ``lines``, and what the docs and expansions
    disagree about (a synopsis without runs, an option no run uses; with ``check_stale``, for the whole docs,
    an expansion whose line is gone)."""
    problems, runs, seen_groups = [], [], set()
    seen_keys = set()
    for d in lines:
        key = normalise(d.text)
        if key in NOT_RUN:
            continue
        if key in expansions:
            seen_keys.add(key)
            name = expansions[key]
            steps = groups[name] if name != "make-demo" else [Step(shorten(a)) for a in makefile_recipe("demo")]
            used = {w for s in steps for a in s.argv for w in (a, a.split("=")[0])}
            missing = sorted(w for w in covered_words(d.text) if w not in used)
            if missing:
                problems.append(f"{d.where}: `{d.text}`: no doc-test run uses {', '.join(missing)} "
                                f"(add one to GROUPS[{name!r}])")
            if name not in seen_groups:
                seen_groups.add(name)
                runs.append((f"{name} ({d.where})", steps))
            continue
        if is_synopsis(d.text) or d.text.startswith("make "):
            problems.append(f"{d.where}: `{d.text}` has placeholders: add its runs to EXPANSIONS/GROUPS in "
                            f"{Path(__file__).name}")
            continue
        argv = shlex.split(d.text)[1:]
        rc = (0,)
        if d.expected_output and "validate" in argv:
            rc = (1,)  # the doc shows the refusal of a bad file
        runs.append((f"{d.where}: {d.text}", [Step(shorten(argv), rc=rc, expect=list(d.expected_output))]))
    if check_stale:
        stale = sorted(set(expansions) - seen_keys)
        problems += [f"EXPANSIONS[{k!r}]: no such line in the docs any more" for k in stale]
    order = {name: i for i, name in enumerate(["make-demo"])}
    runs.sort(key=lambda r: order.get(r[0].split(" ")[0], 1))
    return runs, problems
