"""Robot actions over a command and a done topic (`tcg_bt.ros.executor`): the done report's forms.
The executor through a node and a driver is tested in `test_node`."""
import pytest


def test_done_report_forms():
    from tcg_bt.ros.executor import BadReport, parse_done
    assert parse_done("COMMAND") == ("COMMAND", False, None)
    assert parse_done(" !PROMPT ") == ("PROMPT", True, None)
    assert parse_done("COMMAND#12") == ("COMMAND", False, 12)
    assert parse_done("!PROMPT#3") == ("PROMPT", True, 3)
    assert parse_done('{"action": "A", "id": 4}') == ("A", False, 4)
    assert parse_done('{"action": "A", "failed": true}') == ("A", True, None)
    for bad in ["A#x", "A#\u00b2", "A#" + "9" * 30, '{"action": 1}', '{"action": "A", "id": true}',
                '{"action": "A", "id": 1e400}', '{"action": "A", "more": 1}', "{bad",
                '{"action": "A", "id": ' + "9" * 5000 + "}", "x" * 5000]:
        with pytest.raises(BadReport):
            parse_done(bad)
