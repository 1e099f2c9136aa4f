<!-- A checkerboard ground plane (4 x 4 units) under a point light: the
     highlight and the falloff of N.L across a flat surface. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="res" value="512"/>
    <default name="shininess" value="16"/>
    <default name="sampler" value="multijitter"/>

    <integrator type="course"/>

    <sensor type="perspective" id="camera">
        <float name="fov" value="45"/>
        <transform name="to_world">
            <lookat origin="0, 3, 4" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="$sampler">
            <integer name="sample_count" value="$spp"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <string name="pixel_format" value="rgb"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <emitter type="hemisphere" id="environment">
        <rgb name="sky" value="0.25, 0.3, 0.4"/>
        <rgb name="ground" value="0.1, 0.08, 0.06"/>
    </emitter>

    <emitter type="point" id="light">
        <point name="position" x="-1" y="2" z="-0.5"/>
        <rgb name="intensity" value="0.7, 0.67, 0.63"/>
    </emitter>

    <shape type="rectangle">
        <transform name="to_world">
            <scale value="2"/>
            <rotate x="1" angle="-90"/>
        </transform>
        <bsdf type="course_phong">
            <texture type="checkerboard" name="diffuse_reflectance">
                <rgb name="color0" value="0.8, 0.8, 0.75"/>
                <rgb name="color1" value="0.2, 0.25, 0.4"/>
                <transform name="to_uv">
                    <scale x="4" y="4"/>
                </transform>
            </texture>
            <rgb name="specular_reflectance" value="0.5, 0.5, 0.5"/>
            <float name="shininess" value="$shininess"/>
        </bsdf>
    </shape>
</scene>
