"""Which datablocks a build owns, and finding them again.

Each datablock we create gets two custom properties: OWNER_KEY = the calibration name and ROLE_KEY =
what it is (e.g. "view:left01", "board", "animated"). Rebuilding looks them up by these tags, not by
name, so renamed objects are still updated and same-named user objects are never taken over.
"""
from __future__ import annotations

import bpy

OWNER_KEY = "zhang_calib"
ROLE_KEY = "zhang_calib_role"
#: The build's collection keeps the fingerprint of the calibration it was built from
#: (result_store.calibration_fingerprint), so the panel can tell a build made before the last Calibrate.
BUILT_FROM_KEY = "zhang_calib_calibration"


def tag(idblock, owner: str, role: str) -> None:
    idblock[OWNER_KEY] = owner
    idblock[ROLE_KEY] = role


def is_ours(idblock, owner: str, role: str | None = None) -> bool:
    if idblock.get(OWNER_KEY) != owner:
        return False
    return role is None or idblock.get(ROLE_KEY) == role


def find(collection_of_ids, owner: str, role: str):
    """The first datablock in e.g. bpy.data.images tagged (owner, role), or None."""
    for idblock in collection_of_ids:
        if is_ours(idblock, owner, role):
            return idblock
    return None


def ensure_collection(scene, owner: str) -> bpy.types.Collection:
    """The build's collection, linked under the scene's master collection; created if missing."""
    coll = find(bpy.data.collections, owner, "collection")
    if coll is None:
        coll = bpy.data.collections.new(owner)
        tag(coll, owner, "collection")
    if coll.name not in scene.collection.children:
        scene.collection.children.link(coll)
    return coll


def ensure_object(collection, owner: str, role: str, name: str, data) -> bpy.types.Object:
    """Our object with this role in `collection`, made or updated to use `data` and be called `name`."""
    obj = None
    for candidate in collection.objects:
        if is_ours(candidate, owner, role):
            obj = candidate
            break
    if obj is not None and (data is None) != (obj.data is None):
        bpy.data.objects.remove(obj)
        obj = None
    if obj is None:
        obj = bpy.data.objects.new(name, data)
        tag(obj, owner, role)
        collection.objects.link(obj)
    else:
        if data is not None and obj.data is not data:
            old = obj.data
            obj.data = data
            if old is not None and old.users == 0:
                _remove_data(old)
        if obj.name != name:
            obj.name = name
    return obj


def remove_stale_objects(collection, owner: str, keep_roles: set[str]) -> int:
    """Remove our objects in `collection` whose role is not in `keep_roles` (and their orphaned data)."""
    removed = 0
    for obj in list(collection.objects):
        if is_ours(obj, owner) and obj.get(ROLE_KEY) not in keep_roles:
            data = obj.data
            bpy.data.objects.remove(obj)
            if data is not None and data.users == 0:
                _remove_data(data)
            removed += 1
    return removed


def _remove_data(data) -> None:
    if isinstance(data, bpy.types.Camera):
        bpy.data.cameras.remove(data)
    elif isinstance(data, bpy.types.Mesh):
        bpy.data.meshes.remove(data)
