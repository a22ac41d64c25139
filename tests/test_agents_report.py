"""The agents' table: what a run recorded of its budget, and what it did not."""

from agents import report


def test_cpu_time_says_when_a_run_did_not_record_it():
    assert report._cpu_time({"wall_seconds": 60.0}) == "not recorded"
    assert report._cpu_time({"cpu_seconds": 90.0}) == "1.5 min"
    assert report._cpu_time({"cpu_seconds": 903.0, "cpu_budget": 900.0}) == "15.1 min (budget 15)"


def test_every_shipped_agent_has_a_row_with_its_cpu_time_column():
    rows = report.rows()
    column = report.COLUMNS.index("CPU time")
    assert rows and all(r[column] == "not recorded" or r[column].endswith(("min", ")"))
                        for r in rows)  # fmt: skip
