"""Many plain DXF entities at once: LWPOLYLINE and LINE records written as group codes and
spliced into the ENTITIES section of a document ezdxf wrote.

A sheet has some 20,000 entities (16,000 of them perforation dashes); made as ezdxf objects
and exported one by one they cost 0.4 ms each, written as text ten times less. ezdxf still
writes everything else (header, tables, layers, the few circles), and the handles used here
are taken from its handle seed before it writes, so its ``$HANDSEED`` stays above them.
"""

from __future__ import annotations

from typing import Any, Iterable

import numpy as np

__all__ = ["DxfRecords", "splice_entities"]


class DxfRecords:
    """Entity records for the modelspace of ``doc`` (an ezdxf document), handles from its
    entity database; :meth:`text` is the group codes, in ezdxf's own format."""

    def __init__(self, doc: Any) -> None:
        self._db = doc.entitydb
        self._owner = doc.modelspace().layout_key
        self._out: list[str] = []

    def _head(self, kind: str, layer: str) -> str:
        return (f"  0\n{kind}\n  5\n{self._db.next_handle()}\n330\n{self._owner}\n100\nAcDbEntity\n"
                f"  8\n{layer}\n")

    def lwpolyline(self, points: np.ndarray, layer: str, closed: bool = False) -> None:
        """points : (n, 2) mm"""
        pts = np.asarray(points, dtype=float).tolist()  # Python floats: str() as ezdxf writes them
        xy = "".join(f" 10\n{x}\n 20\n{y}\n" for x, y in pts)
        self._out.append(self._head("LWPOLYLINE", layer) +
                         f"100\nAcDbPolyline\n 90\n{len(pts)}\n 70\n{1 if closed else 0}\n{xy}")

    def line(self, start: Iterable[float], end: Iterable[float], layer: str) -> None:
        (x0, y0), (x1, y1) = (map(float, start)), (map(float, end))
        self._out.append(self._head("LINE", layer) +
                         f"100\nAcDbLine\n 10\n{x0}\n 20\n{y0}\n 30\n0.0\n 11\n{x1}\n 21\n{y1}\n 31\n0.0\n")

    def text(self) -> str:
        return "".join(self._out)


def splice_entities(dxf: str, records: str) -> str:
    """``dxf`` (a whole document's text) with ``records`` at the end of its ENTITIES section."""
    start = dxf.index("  0\nSECTION\n  2\nENTITIES\n")
    end = dxf.index("  0\nENDSEC\n", start)
    return dxf[:end] + records + dxf[end:]
