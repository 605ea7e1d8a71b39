"""tcg_bt.files: guarded reads (piece by piece where the reader allows it), atomic writes,
one writer at a time. (Through the command line: tests/acceptance/test_reliability.py.)"""
import os
import subprocess
import sys
import textwrap

import pytest

from sim_humans.operator import TRANSITIONS, generate, write_set
from tcg_bt.errors import InputError
from tcg_bt.files import CheckedReader, atomic_write, exclusive_lock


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


def test_a_listed_file_replaced_after_the_listing_is_read_the_careful_way(tmp_path):
    """The folder listing spares a stat for what it saw as a regular file; should the path
    have become a link, a FIFO or a folder since, reading says what it is, never hangs."""
    from tcg_bt.demonstrations import list_files
    from tcg_bt.files import read_listed_text, read_text
    folder = tmp_path / "demos"
    write_set(generate("object_naming", 2, seed=2), folder, fmt="text",
              transitions=TRANSITIONS["object_naming"])
    outside = tmp_path / "outside.txt"          # a link to a file of the folder is read once
    outside.write_text(sorted(folder.iterdir())[0].read_text())
    (folder / "link.txt").symlink_to(outside)
    os.mkfifo(folder / "pipe.txt")
    files, regular = list_files([folder])
    assert dict(zip(map(os.path.basename, files), regular)) == {
        "link.txt": False, "object_naming_000.txt": True, "object_naming_001.txt": True,
        "pipe.txt": False}
    first, second = files[1], files[2]
    assert read_listed_text(first) == read_text(first)
    os.replace(folder / "link.txt", second)             # now a link to a copy of the first file
    assert read_listed_text(second) == read_text(first)
    os.unlink(second)
    os.mkfifo(second)
    with pytest.raises(InputError, match="cannot read file: a FIFO, expected a regular file"):
        read_listed_text(second)
    os.unlink(second)
    os.mkdir(second)
    with pytest.raises(InputError, match="cannot read file: a folder, expected a regular file"):
        read_listed_text(second)
    os.rmdir(second)
    with pytest.raises(InputError, match="cannot read file: No such file or directory"):
        read_listed_text(second)


def test_atomic_write_into_a_missing_folder(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        atomic_write(tmp_path / "no" / "f.txt", "x")


def test_the_lock_excludes_a_second_holder_and_leaves_no_file(tmp_path):
    m = tmp_path / "m.yaml"
    probe = textwrap.dedent("""
        import fcntl, os, sys
        fd = os.open(sys.argv[1], os.O_RDWR)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            print("free")
        except BlockingIOError:
            print("held")
    """)
    with exclusive_lock(m):
        lock = tmp_path / ".m.yaml.lock"
        assert lock.exists()
        out = subprocess.run([sys.executable, "-c", probe, str(lock)], capture_output=True, text=True)
        assert out.stdout.strip() == "held"
    assert list(tmp_path.iterdir()) == []
    with exclusive_lock(m):                 # and it can be taken again
        pass
    assert list(tmp_path.iterdir()) == []
