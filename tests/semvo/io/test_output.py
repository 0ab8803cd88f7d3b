"""Output folders: made with their parents, or one error naming what is in the way."""

import pytest

from semvo.errors import SemvoError, describe_error
from semvo.io.output import OutputError, make_folder


def test_make_folder_creates_parents_and_accepts_an_existing_folder(tmp_path):
    folder = make_folder(tmp_path / "a" / "b")
    assert folder.is_dir()
    assert make_folder(folder) == folder


@pytest.mark.parametrize("below", ["", "deeper/still"])
def test_a_file_in_the_way_is_named(tmp_path, below):
    blocker = tmp_path / "taken"
    blocker.write_text("a file")
    with pytest.raises(OutputError, match=f"{blocker} is a file, not a folder"):
        make_folder(blocker / below if below else blocker)
    assert issubclass(OutputError, SemvoError)


def test_describe_error_gives_the_file_and_the_reason_of_an_os_error():
    assert describe_error(FileNotFoundError(2, "No such file or directory", "x.png")) == (
        "x.png: No such file or directory"
    )
    assert describe_error(OSError(28, "No space left on device")) == "No space left on device"
    assert describe_error(SemvoError("calib.yaml: bad")) == "calib.yaml: bad"
