"""Build Scene, one module per datablock; `build.py` puts them together.

Everything we create is tagged with the custom property OWNER_KEY (see `ownership.py`), so building
again finds and updates our datablocks in place and never touches anything else.
"""
