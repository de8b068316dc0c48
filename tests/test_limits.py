"""The bounded readers every loader of outside files shares (:mod:`cso_tutorial.limits`)."""

from __future__ import annotations

import io
import os
import zipfile

import pytest
import torch

from cso_tutorial.limits import check_zip, load_torch, nesting_depth, parse_json, read_bytes


def test_read_bytes_reads_up_to_the_limit_and_refuses_past_it(tmp_path):
    path = tmp_path / "f.bin"
    path.write_bytes(b"x" * 10)
    assert read_bytes(path, 10, "the file") == b"x" * 10
    with pytest.raises(ValueError, match=r"f\.bin: the file is 10 bytes, above the limit of 9 "):
        read_bytes(path, 9, "the file", "SOME_LIMIT sets it")


def test_read_bytes_refuses_what_is_not_a_regular_file(tmp_path):
    with pytest.raises(ValueError, match=r"the file must be a regular file; this is a directory"):
        read_bytes(tmp_path, 10, "the file")
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)  # reading it would wait for a writer forever
    with pytest.raises(ValueError, match=r"pipe: the file must be a regular file; this is a pipe"):
        read_bytes(fifo, 10, "the file")
    with pytest.raises(FileNotFoundError):
        read_bytes(tmp_path / "none", 10, "the file")


def test_check_zip_uses_the_sizes_the_headers_declare(tmp_path):
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("a", b" " * 5000)  # a few bytes compressed
        zf.writestr("b", b"")
    with zipfile.ZipFile(buffer) as zf:
        check_zip(zf, "z.zip", member_limit=5000, total_limit=5000, max_members=2)
        with pytest.raises(ValueError, match=r"z\.zip: member 'a' \(uncompressed\) is 5,000 by"):
            check_zip(zf, "z.zip", member_limit=4999, total_limit=10**6)
        with pytest.raises(ValueError, match=r"z\.zip: member 'a' \(uncompressed\) is 5,000 by"):
            check_zip(zf, "z.zip", member_limit=10**6, total_limit=10**6, limits={"a": 10})
        with pytest.raises(ValueError, match=r"z\.zip: the members' total is 5,000 bytes"):
            check_zip(zf, "z.zip", member_limit=10**6, total_limit=4999)
        with pytest.raises(ValueError, match=r"z\.zip: 2 members, above the limit of 1"):
            check_zip(zf, "z.zip", member_limit=10**6, total_limit=10**6, max_members=1)


def test_parse_json_bounds_the_nesting():
    assert parse_json(b'{"a": [1, [2]]}', "f.json", 3) == {"a": [1, [2]]}
    assert nesting_depth({"a": [1, [2]]}) == 3 and nesting_depth(5) == 0
    with pytest.raises(ValueError, match=r"f\.json: JSON nested 3 lists and objects deep, above"):
        parse_json(b'{"a": [1, [2]]}', "f.json", 2)
    with pytest.raises(ValueError, match=r"f\.json: JSON nested too deeply"):
        parse_json(b"[" * 100_000 + b"]" * 100_000, "f.json", 32)
    with pytest.raises(ValueError, match=r"f\.json: not valid JSON \("):
        parse_json(b"\xff{", "f.json", 32)


def test_load_torch_refuses_a_torch_zip_whose_members_unpack_past_the_limit():
    buffer = io.BytesIO()
    torch.save({"w": torch.zeros(1000)}, buffer)
    data = buffer.getvalue()
    assert torch.equal(load_torch(data, "w.pt", 10**6)["w"], torch.zeros(1000))
    with pytest.raises(ValueError, match=r"w\.pt: member '.*' \(uncompressed\) is 4,000 bytes"):
        load_torch(data, "w.pt", 3999)
