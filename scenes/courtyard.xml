<?xml version="1.0" encoding="utf-8"?>
<!--
  Courtyard: a house front on a paved courtyard under Mitsuba's `sunsky` (Hosek-Wilkie sky and
  sun, the sun 40 degrees above the horizon, from the front left). Mitsuba's `sunsky` has z up in its own
  frame: its `to_world` turns it to this scene's y up; `sun_direction` is in world space. The house (an 8 m x
  4 m x 5 m box, plastered) with a door (wood), two windows (dark glossy `plastic`) and a flat
  overhanging roof slab; low garden walls on both sides; paving (bitmap textures/paving.png,
  1 m slabs of four greys) over a 16 m x 14 m ground; a tree (a sphere crown on a cylinder
  trunk). The sky is open: light leaves the scene.
-->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="res" value="256"/>

    <integrator type="path">
        <integer name="max_depth" value="-1"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="55"/>
        <transform name="to_world">
            <lookat origin="-3.5, 1.7, 9" target="0.5, 2.0, -1.5" up="0, 1, 0"/>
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

    <emitter type="sunsky" id="sky">
        <transform name="to_world">
            <rotate x="1" angle="-90"/>
        </transform>
        <vector name="sun_direction" x="-0.45" y="0.643" z="0.62"/>
        <float name="turbidity" value="3"/>
    </emitter>

    <bsdf type="diffuse" id="mat-plaster">
        <rgb name="reflectance" value="0.78, 0.7, 0.55"/>
    </bsdf>
    <bsdf type="diffuse" id="mat-stone">
        <rgb name="reflectance" value="0.5, 0.48, 0.44"/>
    </bsdf>
    <bsdf type="plastic" id="mat-window">
        <rgb name="diffuse_reflectance" value="0.04, 0.05, 0.07"/>
        <float name="int_ior" value="1.5"/>
    </bsdf>

    <shape type="rectangle" id="ground">
        <transform name="to_world">
            <scale x="8" y="7"/>
            <rotate x="1" angle="-90"/>
            <translate z="2"/>
        </transform>
        <bsdf type="diffuse">
            <texture type="bitmap" name="reflectance">
                <string name="filename" value="textures/paving.png"/>
                <transform name="to_uv">
                    <scale x="8" y="7"/>
                </transform>
            </texture>
        </bsdf>
    </shape>

    <shape type="cube" id="house">
        <transform name="to_world">
            <scale x="4" y="2" z="2.5"/>
            <translate y="2" z="-3.5"/>
        </transform>
        <ref id="mat-plaster"/>
    </shape>
    <shape type="cube" id="roof">
        <transform name="to_world">
            <scale x="4.4" y="0.12" z="3.0"/>
            <translate y="4.12" z="-3.2"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.35, 0.2, 0.15"/>
        </bsdf>
    </shape>
    <shape type="rectangle" id="door">
        <transform name="to_world">
            <scale x="0.55" y="1.1"/>
            <translate x="0.6" y="1.1" z="-0.99"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.35, 0.2, 0.1"/>
        </bsdf>
    </shape>
    <shape type="rectangle" id="window-0">
        <transform name="to_world">
            <scale x="0.6" y="0.7"/>
            <translate x="-2.2" y="2.3" z="-0.99"/>
        </transform>
        <ref id="mat-window"/>
    </shape>
    <shape type="rectangle" id="window-1">
        <transform name="to_world">
            <scale x="0.6" y="0.7"/>
            <translate x="2.6" y="2.3" z="-0.99"/>
        </transform>
        <ref id="mat-window"/>
    </shape>

    <shape type="cube" id="garden-wall-0">
        <transform name="to_world">
            <scale x="0.15" y="0.6" z="3.5"/>
            <translate x="-5.5" y="0.6" z="1.5"/>
        </transform>
        <ref id="mat-stone"/>
    </shape>
    <shape type="cube" id="garden-wall-1">
        <transform name="to_world">
            <scale x="0.15" y="0.6" z="3.5"/>
            <translate x="5.5" y="0.6" z="1.5"/>
        </transform>
        <ref id="mat-stone"/>
    </shape>

    <shape type="cylinder" id="trunk">
        <point name="p0" x="3.2" y="0" z="2.5"/>
        <point name="p1" x="3.2" y="2.2" z="2.5"/>
        <float name="radius" value="0.15"/>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.3, 0.2, 0.12"/>
        </bsdf>
    </shape>
    <shape type="sphere" id="crown">
        <point name="center" x="3.2" y="3.0" z="2.5"/>
        <float name="radius" value="1.1"/>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.12, 0.3, 0.08"/>
        </bsdf>
    </shape>
</scene>
