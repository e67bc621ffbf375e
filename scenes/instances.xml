<?xml version="1.0" encoding="utf-8"?>
<!--
  Instances: one `shapegroup` (a stool: a 0.4 m square seat on four legs, six `cube`s, 72
  triangles) placed four times by `instance` along a 5 m floor in front of a back wall, each
  turned differently, and lit differently: a warm area light (a 1 m x 0.6 m panel) stands at the
  left end facing right, so the stools get darker from left to right, and a cool `point` light
  hangs over the rightmost one. The room is open (no ceiling, no side walls).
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
            <lookat origin="0.3, 1.8, -3.6" target="0, 0.4, 0.3" up="0, 1, 0"/>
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

    <bsdf type="diffuse" id="mat-wood">
        <rgb name="reflectance" value="0.55, 0.38, 0.22"/>
    </bsdf>
    <bsdf type="plastic" id="mat-seat">
        <rgb name="diffuse_reflectance" value="0.15, 0.35, 0.3"/>
        <float name="int_ior" value="1.5"/>
    </bsdf>

    <shape type="shapegroup" id="stool">
        <shape type="cube">
            <transform name="to_world">
                <scale x="0.2" y="0.025" z="0.2"/>
                <translate y="0.475"/>
            </transform>
            <ref id="mat-seat"/>
        </shape>
        <shape type="cube">
            <transform name="to_world">
                <scale x="0.02" y="0.225" z="0.02"/>
                <translate x="-0.16" y="0.225" z="-0.16"/>
            </transform>
            <ref id="mat-wood"/>
        </shape>
        <shape type="cube">
            <transform name="to_world">
                <scale x="0.02" y="0.225" z="0.02"/>
                <translate x="0.16" y="0.225" z="-0.16"/>
            </transform>
            <ref id="mat-wood"/>
        </shape>
        <shape type="cube">
            <transform name="to_world">
                <scale x="0.02" y="0.225" z="0.02"/>
                <translate x="0.16" y="0.225" z="0.16"/>
            </transform>
            <ref id="mat-wood"/>
        </shape>
        <shape type="cube">
            <transform name="to_world">
                <scale x="0.02" y="0.225" z="0.02"/>
                <translate x="-0.16" y="0.225" z="0.16"/>
            </transform>
            <ref id="mat-wood"/>
        </shape>
        <shape type="cube">
            <transform name="to_world">
                <scale x="0.2" y="0.02" z="0.02"/>
                <translate y="0.2" z="-0.16"/>
            </transform>
            <ref id="mat-wood"/>
        </shape>
    </shape>

    <shape type="instance" id="stool-0">
        <ref id="stool"/>
        <transform name="to_world">
            <rotate y="1" angle="10"/>
            <translate x="-1.5" z="0.2"/>
        </transform>
    </shape>
    <shape type="instance" id="stool-1">
        <ref id="stool"/>
        <transform name="to_world">
            <rotate y="1" angle="-30"/>
            <translate x="-0.5" z="-0.1"/>
        </transform>
    </shape>
    <shape type="instance" id="stool-2">
        <ref id="stool"/>
        <transform name="to_world">
            <rotate y="1" angle="45"/>
            <translate x="0.5" z="0.3"/>
        </transform>
    </shape>
    <shape type="instance" id="stool-3">
        <ref id="stool"/>
        <transform name="to_world">
            <rotate y="1" angle="80"/>
            <translate x="1.5" z="0"/>
        </transform>
    </shape>

    <shape type="rectangle" id="floor">
        <transform name="to_world">
            <scale x="2.5" y="1.5"/>
            <rotate x="1" angle="-90"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.6, 0.6, 0.58"/>
        </bsdf>
    </shape>
    <shape type="rectangle" id="back-wall">
        <transform name="to_world">
            <scale x="2.5" y="1.25"/>
            <rotate y="1" angle="180"/>
            <translate y="1.25" z="1.5"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.7, 0.68, 0.62"/>
        </bsdf>
    </shape>

    <shape type="rectangle" id="panel-light">
        <transform name="to_world">
            <scale x="0.5" y="0.3"/>
            <rotate y="1" angle="90"/>
            <translate x="-2.45" y="0.8" z="0.1"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.0, 0.0, 0.0"/>
        </bsdf>
        <emitter type="area">
            <rgb name="radiance" value="12, 10, 7"/>
        </emitter>
    </shape>
    <emitter type="point" id="bulb">
        <point name="position" x="1.5" y="1.5" z="0"/>
        <rgb name="intensity" value="1.2, 1.6, 2.2"/>
    </emitter>
</scene>
