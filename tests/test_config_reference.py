"""docs/CONFIG.md documents every key each config accepts, where it is accepted.

The accepted keys come from the code itself: an unknown key planted in each table makes the
parser list what it accepts there; each of them must appear (as `key`) in that table's section
of the reference, so a key added to the code without documentation fails here."""

import copy
import re
from pathlib import Path

import pytest
from rotorfault.generator.config import ConfigError, load_toml, parse_simulation, resolve_config
from rotorfault.generator.sampling import plan_corpus

REPO = Path(__file__).resolve().parent.parent
DOC = (REPO / "docs" / "CONFIG.md").read_text()


def _section(heading: str) -> str:
    """The text under the ``### heading`` of the reference, up to the next heading."""
    m = re.search(rf"^### {re.escape(heading)}\n(.*?)(?=^##)", DOC + "\n##", re.DOTALL | re.MULTILINE)
    assert m, f"docs/CONFIG.md has no section '### {heading}'"
    return m.group(1)


def _accepted(config: dict, path: tuple, parse) -> list[str]:
    """What the parser accepts in the table at ``path`` (from the error an unknown key gives)."""
    c = copy.deepcopy(config)
    node = c
    for part in path:
        node = node.setdefault(part, {}) if isinstance(part, str) else node[part]
    node["zz_not_a_key"] = 1
    with pytest.raises(ConfigError) as err:
        parse(c)
    m = re.search(r"zz_not_a_key \(accepted(?: here)?: ([^)]*)\)", str(err.value))
    assert m, str(err.value)
    return [k.strip() for k in m.group(1).split(",") if k.strip()]


def _corpus(c):
    return plan_corpus(c, REPO / "configs")


def _sim(c):
    return parse_simulation(c)


def _corpus_configs():
    samples = load_toml(REPO / "configs" / "rig_25k6.toml")
    samples["windows"] = 14
    samples["window"] = {"length": 4096, "hop": 2048, "per_run": 2}
    revs = copy.deepcopy(samples)
    revs["window"] = {"revolutions": 8, "hop_revolutions": 4, "per_run": 2}
    revs["measurement"]["floor_spectrum"] = {"f_hz": [10.0, 1000.0], "amplitude": [1.0, 1.0]}
    return samples, revs


CORPUS_TABLES = [((), "top level (corpus)"), (("window",), "`[window]` (corpus)"),
                 (("operating",), "`[operating]` (corpus)"), (("measurement",), "`[measurement]` (corpus)"),
                 (("measurement", "floor_spectrum"), "`[measurement.floor_spectrum]` (corpus)"),
                 (("randomise",), "`[randomise]` (corpus)"),
                 (("severity", "outer"), "`[severity.outer]`, `[severity.inner]`, `[severity.ball]` (corpus)"),
                 (("severity", "inner"), "`[severity.outer]`, `[severity.inner]`, `[severity.ball]` (corpus)"),
                 (("severity", "ball"), "`[severity.outer]`, `[severity.inner]`, `[severity.ball]` (corpus)"),
                 (("severity", "misalignment"), "`[severity.misalignment]` (corpus)")]


@pytest.mark.parametrize("path, heading", CORPUS_TABLES)
def test_every_corpus_key_is_documented_in_its_table(path, heading):
    text = _section(heading)
    for config in _corpus_configs():
        if path == ("measurement", "floor_spectrum") and "floor_spectrum" not in config["measurement"]:
            continue
        missing = [k for k in _accepted(config, path, _corpus) if f"`{k}`" not in text]
        assert not missing, f"{heading}: accepted but not documented: {missing}"


SIM_TABLES = [("inner_outer", (), "top level (simulation)"), ("inner_outer", ("rig",), "`[rig]`"),
              ("inner_outer", ("rig", "bearing"), "`[rig.bearing]`"), ("inner_outer", ("rig", "housing"), "`[rig.housing]`"),
              ("inner_outer", ("rig", "shaft"), "`[rig.shaft]`"),
              ("inner_outer", ("rig", "shaft", "disks", 0), "`[[rig.shaft.disks]]`"),
              ("inner_outer", ("rig", "unbalance"), "`[rig.unbalance]`"),
              ("inner_outer", ("operating",), "`[operating]` (simulation)"),
              ("inner_outer", ("measurement",), "`[measurement]` (simulation)"),
              ("inner_outer", ("defects", 0), "`[[defects]]`"), ("inner_tilt", ("tilts", 0), "`[[tilts]]`"),
              ("shaft_misalignment", ("misalignment",), "`[misalignment]`"), ("inner_outer", ("solver",), "`[solver]`")]


@pytest.mark.parametrize("example, path, heading", SIM_TABLES)
def test_every_simulation_key_is_documented_in_its_table(example, path, heading):
    config = resolve_config(REPO / "configs" / "examples" / f"{example}.toml")
    text = _section(heading)
    missing = [k for k in _accepted(config, path, _sim) if f"`{k}`" not in text]
    assert not missing, f"{heading}: accepted but not documented: {missing}"


def test_every_rig_manifest_key_is_documented(tmp_path):
    from rotorfault.datasets.importers import RECORDING_KEYS

    text = _section("`[defaults]` and `[[recording]]`")
    missing = [k for k in RECORDING_KEYS if f"`{k}`" not in text]
    assert not missing, f"rig manifest keys not documented: {missing}"
