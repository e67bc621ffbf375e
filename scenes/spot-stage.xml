<?xml version="1.0" encoding="utf-8"?>
<!--
  Spot-lit stage: a 6 m x 4 m wooden stage floor and a 3 m high backdrop, no ceiling (an open,
  dark theatre), three `spot` lights 3-4 m up: a warm key light from the front left, a cool fill
  from the front right and a narrow back light. On the stage: a white pedestal with a polished
  copper ball on it (`conductor` Cu), a blue plastic ball and a grey rough-plastic cylinder
  (closed by a disk) standing on the floor.
-->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="res" value="256"/>

    <integrator type="path">
        <integer name="max_depth" value="-1"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world">
            <lookat origin="0.8, 2.2, -5.2" target="0, 0.6, 0.3" up="0, 1, 0"/>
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

    <emitter type="spot" id="key-light">
        <transform name="to_world">
            <lookat origin="-2.5, 3.5, -2.5" target="-0.2, 0.4, 0.4" up="0, 1, 0"/>
        </transform>
        <rgb name="intensity" value="60, 48, 36"/>
        <float name="cutoff_angle" value="28"/>
        <float name="beam_width" value="20"/>
    </emitter>
    <emitter type="spot" id="fill-light">
        <transform name="to_world">
            <lookat origin="3, 3, -2.5" target="0.5, 0.3, 0.5" up="0, 1, 0"/>
        </transform>
        <rgb name="intensity" value="12, 16, 24"/>
        <float name="cutoff_angle" value="35"/>
        <float name="beam_width" value="25"/>
    </emitter>
    <emitter type="spot" id="back-light">
        <transform name="to_world">
            <lookat origin="0.5, 4, 1.8" target="0.3, 0.5, 0.2" up="0, 0, 1"/>
        </transform>
        <rgb name="intensity" value="30, 30, 30"/>
        <float name="cutoff_angle" value="15"/>
        <float name="beam_width" value="10"/>
    </emitter>

    <shape type="rectangle" id="stage">
        <transform name="to_world">
            <scale x="3" y="2"/>
            <rotate x="1" angle="-90"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.45, 0.3, 0.18"/>
        </bsdf>
    </shape>
    <shape type="rectangle" id="backdrop">
        <transform name="to_world">
            <scale x="3" y="1.5"/>
            <rotate y="1" angle="180"/>
            <translate y="1.5" z="2"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.35, 0.1, 0.12"/>
        </bsdf>
    </shape>

    <shape type="cube" id="pedestal">
        <transform name="to_world">
            <scale x="0.3" y="0.4" z="0.3"/>
            <translate x="-0.6" y="0.4" z="0.3"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.75, 0.75, 0.72"/>
        </bsdf>
    </shape>
    <shape type="sphere" id="copper-ball">
        <point name="center" x="-0.6" y="1.05" z="0.3"/>
        <float name="radius" value="0.25"/>
        <bsdf type="conductor">
            <string name="material" value="Cu"/>
        </bsdf>
    </shape>
    <shape type="sphere" id="blue-ball">
        <point name="center" x="0.5" y="0.3" z="-0.4"/>
        <float name="radius" value="0.3"/>
        <bsdf type="plastic">
            <rgb name="diffuse_reflectance" value="0.08, 0.15, 0.55"/>
            <float name="int_ior" value="1.5"/>
        </bsdf>
    </shape>
    <bsdf type="roughplastic" id="mat-cylinder">
        <rgb name="diffuse_reflectance" value="0.5, 0.5, 0.5"/>
        <float name="alpha" value="0.2"/>
    </bsdf>
    <shape type="cylinder" id="cylinder">
        <point name="p0" x="1.0" y="0" z="0.9"/>
        <point name="p1" x="1.0" y="0.9" z="0.9"/>
        <float name="radius" value="0.25"/>
        <ref id="mat-cylinder"/>
    </shape>
    <shape type="disk" id="cylinder-top">
        <transform name="to_world">
            <scale x="0.25" y="0.25"/>
            <rotate x="1" angle="-90"/>
            <translate x="1.0" y="0.9" z="0.9"/>
        </transform>
        <ref id="mat-cylinder"/>
    </shape>
</scene>
