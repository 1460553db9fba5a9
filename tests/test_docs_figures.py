"""The docs' measured figures are what their committed records give (`wavegym validate docs`)."""
from __future__ import annotations

import json
import shutil

import pytest

from wavegym.cli import main
from wavegym.validation import docs

ROOT = docs.checkout_root()
pytestmark = pytest.mark.skipif(ROOT is None, reason="the docs and their records are in a source checkout")


def test_every_generated_block_is_what_its_records_give():
    stale = docs.update(ROOT, check=True)
    assert stale == [], f"stale generated blocks in {stale}: run `wavegym validate docs`"
    # the README carries the three tables
    readme = (ROOT / "README.md").read_text()
    assert all(f"<!-- generated: {n} -->" in readme for n in ("accuracy", "default_scene", "speed"))


def _copy_records(tmp_path):
    for rel in (docs.LINEAR_TABLE5, docs.AUTO_TABLE5, docs.DEFAULT_SCENE_RECORD, f"{docs.BENCH}/bench_1thread.json",
                f"{docs.BENCH}/bench_2threads.json", f"{docs.BENCH}/bench_env_2threads.json",
                f"{docs.BENCH}/bench_env_vector.json"):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / rel, tmp_path / rel)
    (tmp_path / "docs" / "page.md").write_text("# page\n\n<!-- generated: speed -->\nold\n<!-- end generated -->\nrest\n")
    (tmp_path / "README.md").write_text("# r\n")


def test_a_changed_record_makes_its_block_stale_and_the_command_rewrites_it(tmp_path):
    _copy_records(tmp_path)
    page = tmp_path / "docs" / "page.md"
    assert docs.update(tmp_path, check=True) == ["docs/page.md"]
    assert docs.update(tmp_path) == ["docs/page.md"] and docs.update(tmp_path, check=True) == []
    text = page.read_text()
    assert text.startswith("# page\n\n<!-- generated: speed -->\n| case |") and text.endswith("<!-- end generated -->\nrest\n")
    assert "| 26,283 | 2 | **4.3 M**" in text  # the 2-thread piston tank's median, 4,325,492 particle-steps/s
    # a new measurement: the block is stale until the command writes the new figure
    rel = tmp_path / docs.BENCH / "bench_2threads.json"
    rec = json.loads(rel.read_text())
    rec[0]["particle_steps_per_s"] = 5.04e6
    rel.write_text(json.dumps(rec))
    assert docs.update(tmp_path, check=True) == ["docs/page.md"]
    docs.update(tmp_path)
    assert "| 26,283 | 2 | **5.0 M**" in page.read_text()


def test_a_block_that_cannot_be_made_is_named_with_its_line(tmp_path):
    _copy_records(tmp_path)
    page = tmp_path / "docs" / "page.md"
    page.write_text("x\n\n<!-- generated: sped -->\n<!-- end generated -->\n")
    with pytest.raises(docs.DocsError, match=r"docs/page.md:3: no generated block named 'sped'"):
        docs.update(tmp_path, check=True)
    page.write_text("<!-- generated: speed -->\nno end\n")
    with pytest.raises(docs.DocsError, match=r"docs/page.md:1: block 'speed' has no"):
        docs.update(tmp_path, check=True)
    page.write_text("<!-- generated: speed -->\n<!-- end generated -->\n")
    (tmp_path / docs.BENCH / "bench_env_2threads.json").unlink()
    with pytest.raises(docs.DocsError, match=r"bench_env_2threads.json: no such record"):
        docs.update(tmp_path, check=True)


def test_the_check_command_exits_0_when_current(capsys):
    assert main(["validate", "docs", "--check"]) == 0


def test_the_agents_sph_table_is_the_reports_rows(tmp_path):
    (tmp_path / "docs" / "agents" / "sph_evaluation").mkdir(parents=True)
    row = {"scene": "configs/agents_heldout/training_h0.40.toml", "controller": "integral_feedback", "episodes": 5,
           "seeds": 1, "targets_mm": [30.0, 90.0], "mean_abs_error": 0.0123, "max_abs_error": 0.031, "held": 4,
           "mean_t5_s": 21.04, "episode_seconds": 30.0}
    (tmp_path / docs.AGENTS_SPH_REPORT).write_text(json.dumps([row]))
    text = docs.agents_sph(tmp_path)
    assert "| training_h0.40 | integral feedback | 5 (1) | 1.2 / 3.1 % | 4 of 5 | 21.0 |" in text
    assert "Targets 30-90 mm, 30 s episodes" in text
