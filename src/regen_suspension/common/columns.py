"""Named columns whose count is derived, not kept in step by hand.

``A, B, C, N_ABC, *_ = COLUMNS`` numbers ``A``, ``B``, ``C`` 0, 1, 2 and sets ``N_ABC`` to
their count, 3 (the starred rest is discarded): adding a column is adding its name before the
count. The names are plain module constants, so compiled code reads them as constants.
"""

#: more columns than any layout has
COLUMNS = range(1024)
