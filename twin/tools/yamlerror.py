"""A YAML syntax error as the CLI shows it (issue 31): one line naming the file, the line and
the column and what the parser expected, and below it the line at fault with a caret."""

from __future__ import annotations

import yaml

from twin.errors import InputError


class YamlSyntaxError(InputError):
    """A YAML file that does not parse: the one line names the line and column; ``snippet``
    (printed below it by the CLI) shows the line with a caret under the column."""

    def __init__(self, source: str, key: str, expected: str, snippet: str = "") -> None:
        super().__init__(source, key, expected)
        self.snippet = snippet


def yaml_error(source: str, text: str, exc: yaml.YAMLError) -> YamlSyntaxError:
    mark = getattr(exc, "problem_mark", None)
    expected = getattr(exc, "expected", None)
    if expected is None:
        problem = " ".join(str(getattr(exc, "problem", "") or "").split())
        expected = f"valid YAML ({problem})" if problem else "valid YAML"
    if mark is None:
        return YamlSyntaxError(source, "<file>", expected)
    line, col = int(mark.line), int(mark.column)
    lines = text.splitlines()
    snippet = ""
    if 0 <= line < len(lines):
        shown = lines[line][:200].expandtabs(1)
        snippet = f"  {line + 1} | {shown}\n  {' ' * len(str(line + 1))} | {' ' * min(col, 200)}^"
    return YamlSyntaxError(source, f"line {line + 1}, column {col + 1}", expected, snippet)
