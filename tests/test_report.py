"""`spacerobot-mj report` rewrites docs/reproduction.md but keeps the part benchmarks/sensing.py wrote (no simulation:
the merge on synthetic text, and write_report with its runs replaced by a stub)."""

from spacerobot_mj.rigs import report
from spacerobot_mj.rigs.report import SENSING_BEGIN, SENSING_END, keep_generated

BLOCK = f"{SENSING_BEGIN}\n## Generated\n\n| a | b |\n|---|---|\n| 1 | 2 |\n{SENSING_END}"
NEW = "# Report\n\nnew tables\n"


def test_the_generated_block_is_kept_as_it_is_and_once():
    old = f"# Report\n\nold tables\n\n{BLOCK}\nafter the block\n"
    merged = keep_generated(NEW, old)
    assert merged == NEW + BLOCK + "\n"  # the new report, then the block byte for byte; old text elsewhere gone
    assert keep_generated(NEW, merged) == merged  # regenerating again: the block once, not twice


def test_nothing_to_keep_without_a_complete_block():
    assert keep_generated(NEW, "") == NEW  # no file yet
    assert keep_generated(NEW, "# Report\n\nold tables\n") == NEW
    assert keep_generated(NEW, f"old\n{SENSING_BEGIN}\nhalf a block\n") == NEW  # a begin without its end


def test_the_end_marker_is_the_one_after_the_begin():
    old = f"a stray {SENSING_END} in the text\n\n{BLOCK}\n"
    assert keep_generated(NEW, old) == NEW + BLOCK + "\n"


def test_write_report_keeps_the_block_of_the_file_it_replaces(tmp_path, monkeypatch):
    def stub(scenario, controllers, out, **kw):
        return {"markdown": f"### {scenario.name}", "runs": {c: {"success": True} for c in controllers}}

    monkeypatch.setattr(report, "compare", stub)
    out = tmp_path / "reproduction.md"
    out.write_text(f"# stale report\n\n{BLOCK}\n", encoding="utf-8")
    report.write_report(out, tmp_path / "runs")
    text = out.read_text(encoding="utf-8")
    assert "stale report" not in text and "### extraction" in text
    assert text.count(SENSING_BEGIN) == 1 and text.endswith(BLOCK + "\n")
