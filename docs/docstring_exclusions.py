"""Objects exempt from the numpydoc checks of ``conf.py``, and warnings the build drops.

Each entry is a docstring defect in ``ssao_ref`` with the fix it needs (the docs do not edit the
package). Remove an entry when its docstring is fixed (the build says which entries no warning
needs any more); never add one to make a new object pass: a new object with the same gap
fails the build.
"""

#: Full dotted names (regular expressions, anchored) exempt from
#: ``numpydoc_validation_checks``; the comment says what is missing.
NUMPYDOC_EXCLUDE: set[str] = {
    # PR01 (alias): autodoc documents HBAOLimit as "alias of MethodLimit" and validates that line
    # against the class signature (MethodLimit's own docstring is complete): needs conf.py to
    # skip aliases in validation, or the alias documented as data
    r"^ssao_ref\.oracle\.verdict\.HBAOLimit$",
    # PR01 (alias): as HBAOLimit, for HBAOSpread = MethodSpread
    r"^ssao_ref\.oracle\.verdict\.HBAOSpread$",
}

#: Warnings the build drops: ``(location regex, message regex, the fix)``. The location is
#: the ``path:line`` Sphinx prints (for a docstring, ``docstring of dotted.name``).
KNOWN_WARNINGS: list[tuple[str, str, str]] = [
]
