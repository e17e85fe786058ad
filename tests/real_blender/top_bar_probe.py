"""Runs inside a real Blender with a window (under Xvfb), with factory settings and no add-on: does
Blender draw its top bar after a compositor like Build Scene's is made, with and without its file
browser having been open?

  blender --factory-startup --python top_bar_probe.py -- --out-dir DIR --report report.json --photo P.jpg STEP...

STEP: `browser` opens Blender's own file browser (Image > Open), `escape` cancels it (Escape over it),
`compositor` makes, in plain bpy calls, the kind of compositor Build Scene makes (8 packed float
images, two node groups of Map UV lookups, three frames, Movie Clip and Movie Distortion nodes on a
clip, a Viewer, an Image node on a sequence). After each step a screenshot (`import -window root`) and
the grey spread of the top bar's strip go into the report.
"""
import json
import os
import subprocess
import sys
import time

import bpy
import numpy as np

ARGS = sys.argv[sys.argv.index("--") + 1:]
OPTS = dict(zip(ARGS[0:6:2], ARGS[1:6:2]))
SEQ = ARGS[6:]
OUT_DIR, REPORT, PHOTO = OPTS["--out-dir"], OPTS["--report"], OPTS["--photo"]
log = []


def shot(name):
    path = os.path.join(OUT_DIR, f"{name}.png")
    subprocess.run(["import", "-window", "root", path], check=True, timeout=30)
    image = bpy.data.images.load(path)
    w, h = image.size
    pixels = np.array(image.pixels[:]).reshape(h, w, 4)[::-1]  # y down
    window = bpy.context.window_manager.windows[0]
    top = window.height - max(a.y + a.height for a in window.screen.areas)  # the top bar's strip
    log.append({"step": name, "windows": len(bpy.context.window_manager.windows),
                "spread": round(float(pixels[0:top, :, :3].mean(axis=2).std() * 255), 2)})
    bpy.data.images.remove(image)


def compositor():
    scene = bpy.context.scene
    scene.use_nodes = True
    tree = scene.node_tree
    clip = bpy.data.movieclips.load(PHOTO)
    taps = []
    for k in range(8):
        img = bpy.data.images.new(f"tap{k}", 778, 584, alpha=True, float_buffer=True)
        img.colorspace_settings.name = "Non-Color"
        img.pixels.foreach_set(np.random.rand(778 * 584 * 4).astype(np.float32))
        img.update()
        img.pack()
        taps.append(img)
    groups = []
    for g in range(2):
        group = bpy.data.node_groups.new(f"group{g}", "CompositorNodeTree")
        group.interface.new_socket("Image", in_out="INPUT", socket_type="NodeSocketColor")
        group.interface.new_socket("Image", in_out="OUTPUT", socket_type="NodeSocketColor")
        gin, gout = group.nodes.new("NodeGroupInput"), group.nodes.new("NodeGroupOutput")
        last = None
        for k in range(4):
            uv = group.nodes.new("CompositorNodeImage"); uv.image = taps[4 * g + k]
            mapuv = group.nodes.new("CompositorNodeMapUV"); mapuv.filter_type = "NEAREST"
            group.links.new(gin.outputs[0], mapuv.inputs["Image"]); group.links.new(uv.outputs["Image"], mapuv.inputs["UV"])
            if last is not None:
                add = group.nodes.new("CompositorNodeMixRGB"); add.blend_type = "ADD"
                group.links.new(last, add.inputs[1]); group.links.new(mapuv.outputs["Image"], add.inputs[2])
                last = add.outputs["Image"]
            else:
                last = mapuv.outputs["Image"]
        group.links.new(last, gout.inputs[0])
        groups.append(group)
    seq = bpy.data.images.new("frames", 778, 584, float_buffer=True)
    seq.source = "SEQUENCE"; seq.filepath = "//overscan/####.exr"
    frames = [tree.nodes.new("NodeFrame") for _ in range(3)]
    src = tree.nodes.new("CompositorNodeImage"); src.image = seq; src.frame_duration = 13; src.parent = frames[0]
    g0 = tree.nodes.new("CompositorNodeGroup"); g0.node_tree = groups[0]; g0.parent = frames[0]
    tree.links.new(src.outputs["Image"], g0.inputs[0])
    plain = tree.nodes.new("CompositorNodeRLayers"); plain.parent = frames[0]
    tree.links.new(plain.outputs["Image"], tree.nodes["Composite"].inputs["Image"])
    mc = tree.nodes.new("CompositorNodeMovieClip"); mc.clip = clip; mc.parent = frames[1]
    g1 = tree.nodes.new("CompositorNodeGroup"); g1.node_tree = groups[1]; g1.parent = frames[1]
    viewer = tree.nodes.new("CompositorNodeViewer"); viewer.parent = frames[1]
    tree.links.new(mc.outputs["Image"], g1.inputs[0]); tree.links.new(g1.outputs[0], viewer.inputs["Image"])
    plate = tree.nodes.new("CompositorNodeMovieClip"); plate.clip = clip; plate.parent = frames[2]
    und = tree.nodes.new("CompositorNodeMovieDistortion"); und.clip = clip; und.parent = frames[2]
    render = tree.nodes.new("CompositorNodeRLayers"); render.parent = frames[2]
    dis = tree.nodes.new("CompositorNodeMovieDistortion"); dis.clip = clip; dis.distortion_type = "DISTORT"; dis.mute = True
    dis.parent = frames[2]
    tree.links.new(plate.outputs["Image"], und.inputs["Image"]); tree.links.new(render.outputs["Image"], dis.inputs["Image"])

state = {"i": 0}


def tick():
    i = state["i"]
    if i >= len(SEQ):
        with open(REPORT, "w") as fh:
            json.dump(log, fh)
        sys.stdout.flush()
        os._exit(0)
    step = SEQ[i]
    if step == "browser":
        window = bpy.context.window_manager.windows[0]
        area = next(a for a in window.screen.areas if a.type == "VIEW_3D")
        with bpy.context.temp_override(window=window, area=area, region=area.regions[-1]):
            bpy.ops.image.open("INVOKE_DEFAULT")
    elif step == "escape":
        windows = bpy.context.window_manager.windows
        browser = windows[-1]
        top = windows[0].height - (browser.y + browser.height // 2)
        subprocess.run(["xdotool", "mousemove", str(browser.x + browser.width // 2), str(top)], check=True, timeout=20)
        time.sleep(0.3)
        subprocess.run(["xdotool", "key", "Escape"], check=True, timeout=20)
    elif step == "compositor":
        compositor()
    state["i"] += 1

    def after():  # the screenshot 2.5 s after the step has run, then the next step
        shot(f"{i:02d}-{step}")
        bpy.app.timers.register(tick, first_interval=1.0)

    bpy.app.timers.register(after, first_interval=2.5)
    return None


bpy.app.timers.register(tick, first_interval=3.0)
