"""The element tree of a POMDPX document, each element with its line (:mod:`qbrl.problems.pomdpx`).

Parsed with the standard library's expat, which reports the line of every start tag and of the
first character of its text, so that the reader's :class:`qbrl.ParseError` can name them. A DTD
(``<!DOCTYPE ...>``) is refused, and so is malformed XML.
"""

from __future__ import annotations

from xml.parsers import expat

from ..errors import ParseError

__all__ = ["Node", "element_tree"]


class Node:
    """One XML element: tag, attributes, the line of its start tag, children, text and its line."""

    def __init__(self, tag: str, attrib: dict, line: int):
        self.tag, self.attrib, self.line, self.text_line = tag, attrib, line, line
        self.children: list[Node] = []
        self.parts: list[str] = []

    text = property(lambda self: "".join(self.parts))

    def tokens(self) -> list[tuple[str, int]]:
        """Whitespace-separated tokens of the text, each with its line."""
        out, line = [], self.text_line
        for chunk in self.text.split("\n"):
            out += [(t, line) for t in chunk.split()]
            line += 1
        return out


def element_tree(data: bytes, path: str, *, encoding: str | None) -> Node:
    """The element tree of ``data`` with line numbers (expat; DTDs refused)."""
    parser = expat.ParserCreate(encoding)
    stack: list[Node] = []
    root: list[Node] = []

    def start(tag, attrib):
        node = Node(tag, attrib, parser.CurrentLineNumber)
        (stack[-1].children if stack else root).append(node)
        stack.append(node)

    def chars(data):
        if stack:
            if not stack[-1].parts:
                stack[-1].text_line = parser.CurrentLineNumber
            stack[-1].parts.append(data)

    def doctype(*_):
        raise ParseError("DOCTYPE declarations are not allowed in a POMDPX file", path=path,
                         line=parser.CurrentLineNumber, expected="a plain <pomdpx> document")

    parser.StartElementHandler = start
    parser.EndElementHandler = lambda tag: stack.pop()
    parser.CharacterDataHandler = chars
    parser.StartDoctypeDeclHandler = doctype
    try:
        parser.Parse(data, True)
    except expat.ExpatError as exc:
        raise ParseError(f"malformed XML: {expat.ErrorString(exc.code)}", path=path, line=exc.lineno,
                         expected="a well-formed XML document") from None
    return root[0]
