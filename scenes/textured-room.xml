<?xml version="1.0" encoding="utf-8"?>
<!--
  Textured room: a closed 4 m x 2.5 m x 3 m room (x in [-2, 2], y in [0, 2.5], z in [-1.5, 1.5])
  built from `rectangle`s facing in, with a wooden plank floor (bitmap textures/wood.png, tiled
  4 x 3 times by its `to_uv`) and a framed picture on the back wall (bitmap textures/painting.png
  on a 1.2 m x 0.9 m rectangle 5 mm in front of the wall). A square ceiling light (area emitter),
  a red plastic ball on the floor, a white box with a polished aluminium ball on it.
  Textures: `scenes/textures/make_textures.py`.
-->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="res" value="256"/>

    <integrator type="path">
        <integer name="max_depth" value="-1"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="62"/>
        <transform name="to_world">
            <lookat origin="-1.6, 1.45, -1.3" target="0.3, 0.95, 1.5" up="0, 1, 0"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="$spp"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <bsdf type="diffuse" id="mat-wall">
        <rgb name="reflectance" value="0.75, 0.73, 0.68"/>
    </bsdf>
    <bsdf type="diffuse" id="mat-accent-wall">
        <rgb name="reflectance" value="0.45, 0.55, 0.62"/>
    </bsdf>

    <shape type="rectangle" id="floor">
        <transform name="to_world">
            <scale x="2" y="1.5"/>
            <rotate x="1" angle="-90"/>
        </transform>
        <bsdf type="diffuse">
            <texture type="bitmap" name="reflectance">
                <string name="filename" value="textures/wood.png"/>
                <transform name="to_uv">
                    <scale x="4" y="3"/>
                </transform>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="ceiling">
        <transform name="to_world">
            <scale x="2" y="1.5"/>
            <rotate x="1" angle="90"/>
            <translate y="2.5"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.8, 0.8, 0.8"/>
        </bsdf>
    </shape>
    <shape type="rectangle" id="back-wall">
        <transform name="to_world">
            <scale x="2" y="1.25"/>
            <rotate y="1" angle="180"/>
            <translate y="1.25" z="1.5"/>
        </transform>
        <ref id="mat-wall"/>
    </shape>
    <shape type="rectangle" id="front-wall">
        <transform name="to_world">
            <scale x="2" y="1.25"/>
            <translate y="1.25" z="-1.5"/>
        </transform>
        <ref id="mat-wall"/>
    </shape>
    <shape type="rectangle" id="left-wall">
        <transform name="to_world">
            <scale x="1.5" y="1.25"/>
            <rotate y="1" angle="90"/>
            <translate x="-2" y="1.25"/>
        </transform>
        <ref id="mat-wall"/>
    </shape>
    <shape type="rectangle" id="right-wall">
        <transform name="to_world">
            <scale x="1.5" y="1.25"/>
            <rotate y="1" angle="-90"/>
            <translate x="2" y="1.25"/>
        </transform>
        <ref id="mat-accent-wall"/>
    </shape>

    <shape type="rectangle" id="picture">
        <transform name="to_world">
            <scale x="0.6" y="0.45"/>
            <rotate y="1" angle="180"/>
            <translate x="-0.3" y="1.45" z="1.495"/>
        </transform>
        <bsdf type="diffuse">
            <texture type="bitmap" name="reflectance">
                <string name="filename" value="textures/painting.png"/>
                <!-- the rectangle's v grows upwards, the image's rows downwards -->
                <transform name="to_uv">
                    <scale x="1" y="-1"/>
                </transform>
            </texture>
        </bsdf>
    </shape>

    <shape type="rectangle" id="light">
        <transform name="to_world">
            <scale x="0.35" y="0.35"/>
            <rotate x="1" angle="90"/>
            <translate y="2.49" z="0.2"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.8, 0.8, 0.8"/>
        </bsdf>
        <emitter type="area">
            <rgb name="radiance" value="14, 13, 11"/>
        </emitter>
    </shape>

    <shape type="sphere" id="red-ball">
        <point name="center" x="-0.7" y="0.25" z="0.5"/>
        <float name="radius" value="0.25"/>
        <bsdf type="plastic">
            <rgb name="diffuse_reflectance" value="0.6, 0.08, 0.06"/>
            <float name="int_ior" value="1.5"/>
        </bsdf>
    </shape>
    <shape type="cube" id="box">
        <transform name="to_world">
            <scale x="0.3" y="0.3" z="0.3"/>
            <rotate y="1" angle="25"/>
            <translate x="0.8" y="0.3" z="0.6"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.7, 0.7, 0.68"/>
        </bsdf>
    </shape>
    <shape type="sphere" id="metal-ball">
        <point name="center" x="0.8" y="0.78" z="0.6"/>
        <float name="radius" value="0.18"/>
        <bsdf type="conductor">
            <string name="material" value="Al"/>
        </bsdf>
    </shape>
</scene>
