"""drive-data summary on feature layouts: counts, steps, (slots, dim), rates and accident times."""

from drive.cli.data import main as data_main

from ..baselines.builders import write_feature_dataset


def test_a_feature_split_is_summarised(tmp_path, capsys):
    root = write_feature_dataset(tmp_path / "features", train=6, val=2, test=4)
    assert data_main(["summary", str(root), "--split", "testing"]) == 0
    text = capsys.readouterr().out
    assert "clips              4" in text and "positives          2" in text
    assert "steps_per_clip     [12, 12]" in text and "slots_and_dim      [4, 8]" in text
    assert "fps                [5.0]" in text and "with_boxes         4" in text
