"""tcg_bt.files: guarded reads, piece by piece where the reader allows it."""
import pytest

from tcg_bt.errors import InputError
from tcg_bt.files import CheckedReader


def _read_all(reader: CheckedReader, n: int) -> bytes:
    out = []
    while True:
        piece = reader.read(n)
        if not piece:
            return b"".join(out)
        out.append(piece)


@pytest.mark.parametrize("n", [1, 2, 3, 7, 16384])
def test_a_checked_reader_gives_the_file_whole_across_characters_cut_by_its_pieces(tmp_path, n):
    data = ("GRÜSS_0_s 0.0\n€ 𝄞\n" * 50).encode("utf-8")
    path = tmp_path / "f.txt"
    path.write_bytes(data)
    reader = CheckedReader(path)
    assert _read_all(reader, n) == data and reader.error is None


@pytest.mark.parametrize("n", [1, 5, 16384])
def test_a_checked_reader_ends_at_a_byte_that_is_not_utf8_with_its_offset_and_line(tmp_path, n):
    data = b"a: 1\n" * 5000 + b"b: \xff\n"
    path = tmp_path / "f.yaml"
    path.write_bytes(data)
    reader = CheckedReader(path, "model")
    got = _read_all(reader, n)
    assert len(got) <= 25003 and data.startswith(got)      # never the byte at fault
    assert (reader.error.reason, reader.error.line) == ("not UTF-8 text: byte 0xff at offset 25003", 5001)


def test_a_checked_reader_refuses_a_character_cut_by_the_end_of_the_file(tmp_path):
    path = tmp_path / "f.yaml"
    path.write_bytes(b"format: tcg-bt/1\nx: \"\xc3")
    reader = CheckedReader(path)
    _read_all(reader, 4)
    assert (reader.error.reason, reader.error.line) == ("not UTF-8 text: byte 0xc3 at offset 21", 2)


def test_a_checked_reader_refuses_a_folder_before_reading(tmp_path):
    with pytest.raises(InputError, match="a folder, expected a regular file"):
        CheckedReader(tmp_path, "model")
