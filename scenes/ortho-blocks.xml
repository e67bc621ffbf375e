<?xml version="1.0" encoding="utf-8"?>
<!--
  Orthographic blocks: an architect's site model seen by an `orthographic` camera from above at
  an angle (an axonometric view, 5.2 m wide), under a sun (`directional`, from the upper left,
  40 degrees above the horizon) and a blue sky (`constant`). Seven plastered blocks (`cube`s) of
  different heights and colours, one of them glossy (`roughplastic`), on a 6 m x 6 m ground.
-->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="res" value="256"/>

    <integrator type="path">
        <integer name="max_depth" value="-1"/>
    </integrator>

    <sensor type="orthographic">
        <transform name="to_world">
            <scale x="2.6" y="2.6"/>
            <lookat origin="6, 6.5, -6" target="0, 0.6, 0" up="0, 1, 0"/>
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

    <emitter type="directional" id="sun">
        <vector name="direction" x="0.55" y="-0.643" z="0.53"/>
        <rgb name="irradiance" value="3.2, 3.0, 2.6"/>
    </emitter>
    <emitter type="constant" id="sky">
        <rgb name="radiance" value="0.35, 0.45, 0.65"/>
    </emitter>

    <bsdf type="diffuse" id="mat-white">
        <rgb name="reflectance" value="0.78, 0.76, 0.72"/>
    </bsdf>
    <bsdf type="diffuse" id="mat-ochre">
        <rgb name="reflectance" value="0.7, 0.5, 0.25"/>
    </bsdf>
    <bsdf type="diffuse" id="mat-brick">
        <rgb name="reflectance" value="0.55, 0.25, 0.18"/>
    </bsdf>

    <shape type="rectangle" id="ground">
        <transform name="to_world">
            <scale x="3" y="3"/>
            <rotate x="1" angle="-90"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.4, 0.42, 0.35"/>
        </bsdf>
    </shape>
    <shape type="cube" id="block-0">
        <transform name="to_world">
            <scale x="0.6" y="0.4" z="0.5"/>
            <translate x="-1.6" y="0.4" z="-1.4"/>
        </transform>
        <ref id="mat-white"/>
    </shape>
    <shape type="cube" id="block-1">
        <transform name="to_world">
            <scale x="0.4" y="1.2" z="0.4"/>
            <translate x="-0.3" y="1.2" z="-1.2"/>
        </transform>
        <ref id="mat-ochre"/>
    </shape>
    <shape type="cube" id="block-2">
        <transform name="to_world">
            <scale x="0.7" y="0.6" z="0.35"/>
            <translate x="1.3" y="0.6" z="-1.5"/>
        </transform>
        <ref id="mat-brick"/>
    </shape>
    <shape type="cube" id="block-3">
        <transform name="to_world">
            <scale x="0.45" y="0.8" z="0.9"/>
            <translate x="-1.7" y="0.8" z="0.7"/>
        </transform>
        <ref id="mat-brick"/>
    </shape>
    <shape type="cube" id="block-4">
        <transform name="to_world">
            <scale x="0.5" y="0.3" z="0.5"/>
            <rotate y="1" angle="30"/>
            <translate x="0.1" y="0.3" z="0.3"/>
        </transform>
        <bsdf type="roughplastic">
            <rgb name="diffuse_reflectance" value="0.2, 0.3, 0.5"/>
            <float name="alpha" value="0.15"/>
        </bsdf>
    </shape>
    <shape type="cube" id="block-5">
        <transform name="to_world">
            <scale x="0.8" y="0.5" z="0.4"/>
            <translate x="1.2" y="0.5" z="1.4"/>
        </transform>
        <ref id="mat-white"/>
    </shape>
    <shape type="cube" id="block-6">
        <transform name="to_world">
            <scale x="0.35" y="1.6" z="0.35"/>
            <translate x="1.6" y="1.6" z="0.2"/>
        </transform>
        <ref id="mat-ochre"/>
    </shape>
</scene>
