"""Register and unregister leave nothing behind; the panel classes are there and their poll works."""
import bpy
import pytest

from zhang_calib import blender


def _ours():
    return sorted(name for name in dir(bpy.types) if name.startswith("ZHANGCALIB_"))


def test_register_unregister_round_trip():
    before_types = _ours()
    assert before_types == []
    blender.register()
    try:
        registered = _ours()
        assert {"ZHANGCALIB_PT_main", "ZHANGCALIB_PT_photos", "ZHANGCALIB_PT_results",
                "ZHANGCALIB_UL_photos"} <= set(registered)
        assert hasattr(bpy.types.Scene, "zhang_calib")
        assert {"detect", "calibrate", "build_scene", "do_all", "show_detection"} <= set(dir(bpy.ops.zhangcalib))
    finally:
        blender.unregister()
    assert _ours() == before_types
    assert not hasattr(bpy.types.Scene, "zhang_calib")
    # A second round trip works too (nothing half-registered).
    blender.register()
    blender.unregister()
    assert _ours() == []


def test_every_module_exports_classes_with_blender_names():
    import importlib

    for name in blender.MODULES:
        module = importlib.import_module(f"zhang_calib.blender.{name}")
        for cls in module.CLASSES:
            assert cls.__name__.startswith("ZHANGCALIB_"), cls
            if hasattr(cls, "bl_idname") and issubclass(cls, bpy.types.Operator):
                assert cls.bl_idname.startswith("zhangcalib."), cls


def test_panels_poll_and_draw(addon):
    # Draw each panel with a stand-in layout that records what it is asked to draw: this runs every
    # line of draw() (a real UILayout exists only inside a window's redraw).
    class Recorder:
        def __init__(self):
            self.calls = []

        def __getattr__(self, name):
            def call(*args, **kwargs):
                self.calls.append((name, args, kwargs))
                return self
            return call

    scene = bpy.context.scene
    panels = [getattr(bpy.types, n) for n in dir(bpy.types) if n.startswith("ZHANGCALIB_PT_")]
    # The sidebar's main, results (with quality and model choice), photos, pattern, model, clip lens
    # models, clip camera, export/import, lens fidelity, the lens library and rigs; the Movie Clip Editor's
    # clip camera.
    assert len(panels) == 14
    result_panels = {"ZHANGCALIB_PT_results", "ZHANGCALIB_PT_quality", "ZHANGCALIB_PT_model_choice",
                     "ZHANGCALIB_PT_fidelity"}
    for panel_type in panels:
        # The results and their fidelity table only show once there is a result.
        assert panel_type.poll(bpy.context) == (panel_type.__name__ not in result_panels), panel_type
        if panel_type.__name__ in result_panels:
            continue
        layout = Recorder()
        fake = type("P", (), {"layout": layout})()
        panel_type.draw(fake, bpy.context)
        assert layout.calls, panel_type
    assert scene.zhang_calib.sensor_width == pytest.approx(36.0)
