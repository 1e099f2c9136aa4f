<!-- Model parameters driven by textures. Left: cool-to-warm tone shading
     (cool_warm) whose warmth alternates 0 / 1 in a checkerboard; right:
     Ward's anisotropic highlight whose alpha_x (the roughness along the
     sphere's dp/du, i.e. along the circles of latitude) alternates
     0.05 / 0.5, with alpha_y = 0.1. Up is +z here, the axis of Mitsuba's
     spheres, so that they show their poles at the top (rotating the spheres
     instead would put to_world transforms in the fuzzer's reach, and a NaN
     one makes Mitsuba print a coloured warning). -D spp=N, -D res=N. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="res" value="256"/>
    <!-- the width follows res where only res is given (mitsuba-phong keeps the aspect) -->
    <default name="width" value="512"/>
    <default name="sampler" value="multijitter"/>

    <integrator type="course"/>

    <sensor type="perspective" id="camera">
        <float name="fov" value="40"/>
        <transform name="to_world">
            <lookat origin="0, -6, 0.5" target="0, 0, 0" up="0, 0, 1"/>
        </transform>
        <sampler type="$sampler">
            <integer name="sample_count" value="$spp"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$width"/>
            <integer name="height" value="$res"/>
            <string name="pixel_format" value="rgb"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <emitter type="hemisphere" id="environment">
        <rgb name="sky" value="0.2, 0.22, 0.26"/>
        <rgb name="ground" value="0.08, 0.06, 0.04"/>
        <vector name="up" x="0" y="0" z="1"/>
    </emitter>

    <emitter type="point" id="light">
        <point name="position" x="2" y="-6" z="4"/>
        <rgb name="intensity" value="1, 1, 1"/>
    </emitter>

    <shape type="sphere" id="tone">
        <point name="center" x="-1.15" y="0" z="0"/>
        <bsdf type="shading_model">
            <string name="model" value="cool_warm"/>
            <rgb name="diffuse_reflectance" value="0.6, 0.35, 0.3"/>
            <texture type="checkerboard" name="warmth">
                <float name="color0" value="0"/>
                <float name="color1" value="1"/>
                <transform name="to_uv">
                    <scale x="8" y="4"/>
                </transform>
            </texture>
        </bsdf>
    </shape>

    <shape type="sphere" id="ward">
        <point name="center" x="1.15" y="0" z="0"/>
        <bsdf type="shading_model">
            <string name="model" value="ward"/>
            <rgb name="diffuse_reflectance" value="0.25, 0.3, 0.4"/>
            <rgb name="specular_reflectance" value="0.5, 0.5, 0.5"/>
            <texture type="checkerboard" name="alpha_x">
                <float name="color0" value="0.05"/>
                <float name="color1" value="0.5"/>
                <transform name="to_uv">
                    <scale x="8" y="4"/>
                </transform>
            </texture>
            <float name="alpha_y" value="0.1"/>
        </bsdf>
    </shape>
</scene>
