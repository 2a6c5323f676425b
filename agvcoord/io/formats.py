"""The names of the outside formats agvcoord reads and writes, as plain strings.

Without numpy or pydantic, so that the command line lists them as its choices at start-up.
"""

#: Layout formats ``agvcoord import`` reads (:func:`agvcoord.io.layout.import_layout`).
LAYOUT_FORMATS = ("opentcs", "lif", "movingai")

#: VDA 5050 versions of the orders :mod:`agvcoord.io.vda5050` writes; the first is the default.
VDA5050_VERSIONS = ("2.1.0", "3.0.0")
