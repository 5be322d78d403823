"""Documentation that must stay true: README's observation table, docs/infos.md's keys, no
links or citations to files outside the repository."""

from __future__ import annotations

import re
from pathlib import Path

import marine_cas_env
from marine_cas_env.env.info import BROADCAST_COLUMNS, CONTACT_COLUMNS, TRACK_COLUMNS, VESSEL_COLUMNS
from marine_cas_env.env.observation import default_layout

ROOT = Path(__file__).resolve().parents[1]


def _between(text: str, start: str, end: str) -> str:
    a = text.index(start)
    a = text.index("\n", a) + 1
    return text[a : text.index(end, a)].strip()


def test_readme_observation_table_is_the_generated_one() -> None:
    readme = (ROOT / "README.md").read_text()
    block = _between(readme, "<!-- observation-table:start", "<!-- observation-table:end")
    layout = default_layout()
    assert block == layout.table().strip()
    assert f"({layout.size} entries with the defaults)" in readme
    assert layout.size == marine_cas_env.parallel_env().observation_space("asc_0").shape[0]


def test_docs_infos_names_every_info_key_and_column() -> None:
    doc = (ROOT / "docs" / "infos.md").read_text()
    env = marine_cas_env.parallel_env("paper_fig1")
    _, infos = env.reset(seed=0)
    _, _, _, _, step_infos = env.step({a: env.action_space(a).sample() for a in env.agents})
    keys = set(infos["asc_0"]) | set(step_infos["asc_0"])
    missing = sorted(k for k in keys if f"`{k}`" not in doc)
    assert not missing, f"docs/infos.md does not describe {missing}"
    for columns in (CONTACT_COLUMNS, TRACK_COLUMNS, BROADCAST_COLUMNS, VESSEL_COLUMNS):
        assert ", ".join(f"`{c}`" for c in columns) in doc


def test_no_reference_to_files_outside_the_repository() -> None:
    """Users cannot read ../shared: docs and code cite docs/design.md instead."""
    offenders = []
    for path in [*ROOT.glob("*.md"), *ROOT.glob("docs/*.md")] + [
        p for d in ("marine_cas_env", "baselines", "training", "benchmarks") for p in (ROOT / d).rglob("*.py")
    ]:
        text = path.read_text()
        if "../shared" in text or re.search(r"\bSPEC (section )?\d", text):
            offenders.append(str(path.relative_to(ROOT)))
    assert not offenders, f"cite docs/design.md, not the internal spec: {offenders}"
