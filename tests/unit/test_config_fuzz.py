"""Config fuzz (issue 10): 1000 mutations of ``config/default.yaml``, each either a valid config the
daemon can be built from, or ``ConfigError`` with located messages. Never another exception,
never more than 10 s for one file.

Mutations are seeded (reproducible): text edits (lines dropped, duplicated, swapped, re-indented,
truncated, bytes inserted) and value edits (a leaf replaced by a hostile scalar: impossible
dates, 5000-digit integers, NaN, infinities, NUL bytes, deep nesting, alias bombs and loops,
foreign tags, huge strings, wrong types), and the slow parse of issue 24: 254 KB of nested empty
flow sequences under an unknown key (10 s of CPU once). A hang trips ``faulthandler``, which
dumps the stack and ends the run: a hang can never pass; and no case may cost more than
:data:`CPU_BOUND_S` of CPU (what ``check-config`` answers within: CPU, not wall time, so a loaded
machine does not make it flaky).
"""

from __future__ import annotations

import faulthandler
import random
import re
import time
from collections import Counter
from pathlib import Path

from supervisor.core.engine import SupervisorCore
from supervisor.core.zones import separation_distances
from supervisor.errors import ConfigError
from supervisor.files.config_file import default_config_path, load_config

CASES = 1000
SEED = 20261214
HANG_S = 10.0
CPU_BOUND_S = 2.0
SLOW_PARSE_SHARE = 0.03

HOSTILE_SCALARS = [
    "2024-13-45", "2024-02-30T25:61:00", "9" * 5000, "-" + "9" * 4400, "0x" + "f" * 5000, "1e400",
    "-1e400", ".nan", ".inf", "-.inf", "-0", "0", "1e-320", '"\\0"', '"a\\0b"', "~", "null", "''",
    "[" * 1500 + "]" * 1500, "{" * 300 + "}" * 300, "*nowhere", "&loop [*loop]",
    "!!python/object:os.system ls",
    "!!binary aGVsbG8=", "!custom 1", "x" * 100_000, "yes", "no", "on", "[]", "{}", "[1, 2, 3]",
    "{a: 1}", "true", "-1", "4294967296", "1.5", '"0660"', "0o777", "0777", "'/dev/zero'", "'\\u0000'",
    "| \n  block", "? complex\n: key", "<<: *a", "&a 1", "!!timestamp 2024-01-01", "!!set {a, b}",
]  # fmt: skip


def _bomb(levels: int) -> str:
    lines = ['z0: &z0 "x"']
    for level in range(1, levels + 1):
        lines.append(f"z{level}: &z{level} [" + ", ".join([f"*z{level - 1}"] * 10) + "]")
    return "\n".join(lines) + "\n"


_VALUE_LINE = re.compile(r"^(\s*(?:- )?[A-Za-z_][\w-]*:)\s+(\S.*?)\s*(#.*)?$")


def slow_parse(size: int) -> str:
    """Nested empty flow sequences under an unknown key, ``size`` bytes: within the size bound,
    ~60 levels deep (within the nesting bound), and 40 µs of parser time per byte."""
    unit = "[" * 60 + "]" * 60
    return "unknown_slow: [" + ", ".join([unit] * max(1, (size - 20) // (len(unit) + 2))) + "]\n"


def _mutate(text: str, rng: random.Random) -> str:
    lines = text.splitlines()
    for _ in range(rng.choice((1, 1, 1, 2, 3))):
        kind = rng.randrange(9)
        i = rng.randrange(len(lines))
        if kind <= 2:  # replace a value with a hostile scalar (the most productive mutation)
            candidates = [k for k, line in enumerate(lines) if _VALUE_LINE.match(line)]
            k = rng.choice(candidates)
            match = _VALUE_LINE.match(lines[k])
            assert match is not None
            lines[k] = f"{match.group(1)} {rng.choice(HOSTILE_SCALARS)}"
        elif kind == 3:
            del lines[i]
        elif kind == 4:
            lines.insert(i, lines[rng.randrange(len(lines))])
        elif kind == 5:
            j = rng.randrange(len(lines))
            lines[i], lines[j] = lines[j], lines[i]
        elif kind == 6:
            lines[i] = " " * rng.choice((1, 2, 3, 5)) + lines[i]
        elif kind == 7:
            junk = rng.choice(
                ("\t", ":", "- ", "&", "*", "!", "[", "{", "%", "@", "`", "\x00", "\ufeff", "'", '"')
            )
            cut = rng.randrange(len(lines[i]) + 1)
            lines[i] = lines[i][:cut] + junk + lines[i][cut:]
        else:
            lines.insert(i, rng.choice(("unknown_key: 1", "gestures: *z9", "control: *z3", "x: *z1")))
            lines[:0] = _bomb(rng.choice((1, 3, 9))).splitlines()
    out = "\n".join(lines) + "\n"
    if rng.random() < SLOW_PARSE_SHARE:
        out += slow_parse(250_000 - len(out.encode()))
    if rng.random() < 0.05:
        out = out[: rng.randrange(len(out))]  # a torn write
    return out


def test_1000_mutated_default_configs_give_no_traceback_and_no_hang(tmp_path: Path) -> None:
    base = default_config_path().read_text(encoding="utf-8")
    rng = random.Random(SEED)
    path = tmp_path / "fuzz.yaml"
    outcomes: Counter[str] = Counter()
    crashes: list[tuple[int, str, str]] = []
    slowest = slowest_cpu = 0.0
    over_cpu: list[tuple[int, float]] = []
    slow_cases = 0
    message = re.compile(rf"^{re.escape(str(path))}:(\d+:)? \S")
    try:
        for case in range(CASES):
            text = _mutate(base, rng)
            path.write_text(text, encoding="utf-8", errors="surrogatepass")
            slow_cases += "unknown_slow:" in text
            faulthandler.dump_traceback_later(HANG_S, exit=True)
            started, started_cpu = time.perf_counter(), time.process_time()
            try:
                cfg = load_config(path)
                SupervisorCore(cfg)  # whatever check-config accepts, the core can be built from
                separation_distances(cfg.proximity)
                outcomes["accepted"] += 1
            except ConfigError as exc:
                outcomes["refused"] += 1
                bad = [e for e in exc.errors if not message.match(e)]
                if bad or not exc.errors:
                    crashes.append((case, "unlocated message", repr(bad[:2] or exc.errors)))
            except Exception as exc:
                crashes.append((case, type(exc).__name__, str(exc)[:200]))
            finally:
                faulthandler.cancel_dump_traceback_later()
            slowest = max(slowest, time.perf_counter() - started)
            cpu = time.process_time() - started_cpu
            slowest_cpu = max(slowest_cpu, cpu)
            if cpu > CPU_BOUND_S:
                over_cpu.append((case, round(cpu, 2)))
    finally:
        faulthandler.cancel_dump_traceback_later()

    print(f"config fuzz: {CASES} cases ({slow_cases} slow-parse), {dict(outcomes)}, slowest {slowest:.2f} s, "
          f"{slowest_cpu:.2f} s CPU")
    assert crashes == [], crashes[:10]
    assert slow_cases >= 10
    assert over_cpu == [], over_cpu  # 0 hangs: no case over the CPU bound
    assert sum(outcomes.values()) == CASES and outcomes["refused"] > CASES // 2
    assert slowest < HANG_S
