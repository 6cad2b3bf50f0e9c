"""The docs' lists that restate the code, written from the code: each stands between ``<!-- generated: NAME -->``
and ``<!-- end: NAME -->`` in README.md or docs/*.md, and :data:`BLOCKS` makes it. ``tests/test_docs.py`` checks
that every block is what the code says.

    python -m spacerobot_mj.rigs.docs [--check] [ROOT]   # rewrite the blocks (or only list the stale ones)
"""

from __future__ import annotations

import re
import sys
from collections.abc import Callable
from pathlib import Path

__all__ = ["BLOCKS", "render", "update"]

FILES = ("README.md", "docs/*.md")
_BLOCK = re.compile(r"(<!-- generated: (?P<name>[a-z_]+) -->\n)(?P<body>.*?)(<!-- end: (?P=name) -->)", re.S)


def _exit_codes() -> str:
    from ..cli import EXIT_CODES

    return "".join(f"- **{code}**: {text}\n" for code, text in EXIT_CODES.items())


def _statuses() -> str:
    from ..core.episode import STATUSES

    return "".join(f"- `{name}`: {text}\n" for name, text in STATUSES.items())


def _channels() -> str:
    from ..core.trajectory import CHANNELS

    rows = ["| array | per row | unit | what |", "|---|---|---|---|"]
    for name, (width, unit, what) in CHANNELS.items():
        rows.append(f"| `{name}` | {'scalar' if width == 1 else width} | {unit} | {what} |")
    rows += [
        "| `contact_state` | scalar | – | the clearance hole only: "
        + ", ".join(f"{i} {s}" for i, s in enumerate(_contact_states()))
        + " |",
        "| `controller.<key>` | the value's | the controller's | every key of the controller's `state()` |",
        "| `qpos` | nq | MuJoCo's | the full MuJoCo state per step (`spacerobot-mj render`) |",
    ]
    return "\n".join(rows) + "\n"


def _contact_states() -> tuple[str, ...]:
    from ..sim.hole import CONTACT_STATES

    return CONTACT_STATES


def _state_keys() -> str:
    from ..controllers.interface import STATE_KEYS

    return "".join(f"- `{key}`: {text}\n" for key, text in STATE_KEYS.items())


def _mcap_topics() -> str:
    """The MCAP's topics: schema, rate, whether a live view streams them."""
    from ..output.blocks import COMPANION_PERIODS_S, TF_RATE_HZ
    from ..output.channels import channel_schemas, topic_of
    from ..output.live import LiveView
    from ..output.mcap_log import SCENE_PERIOD_NS
    from ..output.run_sink import VIDEO_FPS

    rates = {"tf": f"{TF_RATE_HZ} Hz", "scene": f"every {SCENE_PERIOD_NS / 1e9:g} s (and on a live subscription)",
             "state": "every control step", "log": "at each event", "camera": f"{VIDEO_FPS} Hz, with `--video`",
             **{k: f"{1 / p:g} Hz" for k, p in COMPANION_PERIODS_S.items()}}  # fmt: skip
    rows = ["| topic | schema | rate | live view |", "|---|---|---|---|"]
    for key, schema in channel_schemas().items():
        topic = topic_of(key)
        rows.append(f"| `{topic}` | `{schema.name}` | {rates[key]} | {'yes' if LiveView.streams(topic) else 'no'} |")
    return "\n".join(rows) + "\n"


def _dispersible_keys() -> str:
    from ..study.keys import doc_list

    return doc_list()


def _jam_classes() -> str:
    from ..study.jam_map import CLASSES

    return "".join(f"- `{name}`: {text}\n" for name, text in CLASSES.items())


#: block name -> what writes it
BLOCKS: dict[str, Callable[[], str]] = {
    "exit_codes": _exit_codes,
    "statuses": _statuses,
    "channels": _channels,
    "state_keys": _state_keys,
    "mcap_topics": _mcap_topics,
    "dispersible_keys": _dispersible_keys,
    "jam_classes": _jam_classes,
}


def render(name: str) -> str:
    """The text of block ``name``."""
    return BLOCKS[name]()


def update(root: Path, check: bool = False) -> list[str]:
    """Rewrite every generated block under ``root`` (``check``: only compare); returns ``file: block`` of each block
    that was stale, and of each block of :data:`BLOCKS` that no file holds."""
    stale, seen = [], set()
    for pattern in FILES:
        for path in sorted(root.glob(pattern)):
            text = path.read_text(encoding="utf-8")

            def fill(m: re.Match, path: Path = path) -> str:
                name = m["name"]
                seen.add(name)
                body = render(name) if name in BLOCKS else m["body"]
                if name not in BLOCKS or body != m["body"]:
                    stale.append(f"{path.relative_to(root)}: {name}")
                return m.group(1) + body + m.group(4)

            new = _BLOCK.sub(fill, text)
            if new != text and not check:
                path.write_text(new, encoding="utf-8")
    stale += [f"(no file): {name}" for name in BLOCKS if name not in seen]
    return stale


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if a != "--check"]
    out = update(Path(args[0] if args else "."), check="--check" in sys.argv)
    print("\n".join(out) or "every generated block is up to date")
    sys.exit(1 if out and "--check" in sys.argv else 0)
