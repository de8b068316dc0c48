"""Reading files that come from outside within fixed limits, so that no input exhausts memory.

A file is read whole only after its size is checked against a limit, and then with a read that
stops one byte past the limit (a file that grew meanwhile is refused too). A zip member is read
only after the uncompressed size its header declares is checked: :mod:`zipfile` never inflates a
member past that size (one that would fails its CRC check), so a small zip cannot unpack into a
large read. Torch files (``torch.save``'s format is a zip) get the same check on their members
before ``torch.load(..., weights_only=True)`` reads them.

Each limit is a constant of the module that reads the file, whose docstring states it
(:mod:`cso_tutorial.world.mapio`, :mod:`cso_tutorial.navigation.checkpoints`,
:mod:`cso_tutorial.cso.checkpoint`); a larger legitimate file needs that constant raised. Every
refusal is one ``ValueError`` line naming the file (and the member), its size and the limit.

Like :mod:`cso_tutorial.settings`, this module imports nothing else of the package.
"""

from __future__ import annotations

import io
import json
import stat
import zipfile
import zlib
from pathlib import Path
from typing import Any

MiB = 1 << 20
#: Set in a zip entry's flag bits when the member is encrypted.
_ENCRYPTED = 0x1


def too_large(where: str, what: str, size: int, limit: int, hint: str = "") -> str:
    """The message for ``what`` of ``size`` bytes above ``limit``; ``hint`` (in brackets) says
    which constant sets the limit."""
    hint = f" ({hint})" if hint else ""
    return f"{where}: {what} is {size:,} bytes, above the limit of {limit:,} bytes{hint}"


def read_bytes(path: str | Path, limit: int, what: str, hint: str = "") -> bytes:
    """The bytes of the file ``path``, refused if it holds more than ``limit`` bytes.

    Raises:
        FileNotFoundError: ``path`` does not exist.
        ValueError: ``path`` is not a regular file (a folder, a pipe, a device: reading one could
            wait forever), or is larger than ``limit`` (``what`` and ``hint`` word the message).
    """
    path = Path(path)
    info = path.stat()
    if not stat.S_ISREG(info.st_mode):
        kind = "a directory" if stat.S_ISDIR(info.st_mode) else "a pipe, socket or device"
        raise ValueError(f"{path}: {what} must be a regular file; this is {kind}")
    size = info.st_size
    if size > limit:
        raise ValueError(too_large(str(path), what, size, limit, hint))
    with open(path, "rb") as fh:
        data = fh.read(size + 1)  # not limit + 1 at once: read(n) sets aside n bytes first
        if len(data) > size:  # it grew since its size was read: read on, to past the limit
            data += fh.read(limit + 1 - len(data))
    if len(data) > limit:
        raise ValueError(too_large(str(path), what, len(data), limit, hint))
    return data


def check_zip(
    zf: zipfile.ZipFile,
    where: str,
    *,
    member_limit: int,
    total_limit: int,
    max_members: int | None = None,
    limits: dict[str, int] | None = None,
    hint: str = "",
) -> None:
    """Refuse a zip whose members, as their headers declare them, exceed the limits.

    Args:
        zf: The open zip.
        where: The file, for the messages.
        member_limit: Most uncompressed bytes of one member (``limits`` overrides it by name).
        total_limit: Most uncompressed bytes of all members together.
        max_members: Most members (None: any number).
        limits: Per-member limits by member name.
        hint: Which constants set the limits, for the messages.

    Raises:
        ValueError: too many members, a member too large or encrypted, or too large a total.
    """
    infos = zf.infolist()
    if max_members is not None and len(infos) > max_members:
        raise ValueError(f"{where}: {len(infos)} members, above the limit of {max_members}")
    total = 0
    for info in infos:
        if info.flag_bits & _ENCRYPTED:
            raise ValueError(f"{where}: member {info.filename!r} is encrypted")
        limit = (limits or {}).get(info.filename, member_limit)
        if info.file_size > limit:
            what = f"member {info.filename!r} (uncompressed)"
            raise ValueError(too_large(where, what, info.file_size, limit, hint))
        total += info.file_size
    if total > total_limit:
        raise ValueError(too_large(where, "the members' total", total, total_limit, hint))


def read_member(zf: zipfile.ZipFile, name: str, limit: int, where: str) -> bytes:
    """The bytes of member ``name``, at most ``limit`` (checked against its header first).

    Raises:
        KeyError: no such member.
        ValueError: the member is larger than ``limit`` or cannot be inflated (corrupt data, a
            CRC error, an unsupported compression method).
    """
    info = zf.getinfo(name)
    if info.file_size > limit:
        raise ValueError(too_large(where, f"member {name!r}", info.file_size, limit))
    try:
        with zf.open(info) as fh:
            data = fh.read(info.file_size + 1)
    except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError) as err:
        raise ValueError(f"{where}: member {name!r} cannot be read ({err})") from None
    if len(data) > limit:
        raise ValueError(too_large(where, f"member {name!r}", len(data), limit))
    return data


def parse_json(data: bytes | str, where: str, max_depth: int) -> Any:
    """``json.loads`` of ``data``, nested at most ``max_depth`` lists and objects deep.

    The parser is recursive: nesting deeper than the interpreter's recursion limit raises its
    RecursionError, one of the errors named here (nothing else runs inside the parser).

    Raises:
        ValueError: naming ``where``: not UTF-8 JSON, or nested deeper than ``max_depth``.
    """
    try:
        value = json.loads(data)
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ValueError(f"{where}: not valid JSON ({err})") from None
    except RecursionError:
        raise ValueError(f"{where}: JSON nested too deeply (the limit is {max_depth})") from None
    depth = nesting_depth(value)
    if depth > max_depth:
        raise ValueError(
            f"{where}: JSON nested {depth} lists and objects deep, above the limit of {max_depth}"
        )
    return value


def nesting_depth(value: Any) -> int:
    """How many lists/tuples and dicts deep ``value`` nests (0 for a scalar).

    Iterative, so any depth is measured; ``value`` must be a tree (as parsed JSON is), not a
    structure that contains itself.
    """
    deepest, stack = 0, [(value, 1)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, dict):
            children = item.values()
        elif isinstance(item, list | tuple):
            children = item
        else:
            continue
        deepest = max(deepest, depth)
        stack.extend((child, depth + 1) for child in children)
    return deepest


def load_torch(data: bytes, where: str, limit: int, hint: str = "") -> Any:
    """``torch.load(..., weights_only=True)`` of the bytes of a ``torch.save`` file.

    The file must be in ``torch.save``'s zip format (the default since torch 1.6; the older
    format declares its tensors' sizes inside the pickle, so a small file could claim any size);
    its members must unpack to at most ``limit`` bytes together.

    Raises:
        ValueError: naming ``where``: not a torch zip, too large, or not plain tensors and
            containers (``weights_only`` refuses anything else: a pickled object that would run
            code when loaded, or a corrupt file).
    """
    import torch

    try:
        zf = zipfile.ZipFile(io.BytesIO(data))
    except zipfile.BadZipFile:
        raise ValueError(
            f"{where}: not a readable torch state dict (not in torch.save's zip format, the "
            "default since torch 1.6)"
        ) from None
    with zf:
        check_zip(zf, where, member_limit=limit, total_limit=limit, hint=hint)
    try:
        return torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises many types for a corrupt or unsafe file
        raise ValueError(
            f"{where}: not a readable torch state dict (torch.load with weights_only=True "
            f"refused it: {torch_error(err)})"
        ) from None


def torch_error(err: BaseException) -> str:
    """One line of what ``torch.load`` objected to, without its advice to set
    ``weights_only=False`` (which would run the file's code)."""
    lines = [line.strip() for line in str(err).splitlines() if line.strip()]
    if lines and lines[0].startswith("Weights only load failed"):
        # Advice, then the reason, then a pointer to the documentation: keep the reason.
        reasons = [
            line.rsplit("WeightsUnpickler error:", 1)[-1].strip()
            for line in lines[1:]
            if not line.startswith("Check the documentation")
        ]
        lines = [line for line in reasons if line][-1:]
    detail = lines[0] if lines else ""
    return f"{type(err).__name__}: {detail}" if detail else type(err).__name__
