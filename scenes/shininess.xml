<!-- As in the slides: three spheres with shininess 4, 16 and 64. A bigger
     exponent gives a smaller, sharper highlight of the same peak value. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="res" value="256"/>
    <!-- the width follows res where only res is given (mitsuba-phong keeps the aspect) -->
    <default name="width" value="768"/>
    <default name="sampler" value="multijitter"/>

    <integrator type="course"/>

    <sensor type="perspective" id="camera">
        <float name="fov" value="50"/>
        <transform name="to_world">
            <lookat origin="0, 0.5, 7" target="0, 0, 0" up="0, 1, 0"/>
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
        <rgb name="sky" value="0.3, 0.36, 0.48"/>
        <rgb name="ground" value="0.12, 0.09, 0.06"/>
    </emitter>

    <emitter type="point" id="light">
        <point name="position" x="2" y="4" z="6"/>
        <rgb name="intensity" value="1, 1, 1"/>
    </emitter>

    <shape type="sphere">
        <point name="center" x="-2.3" y="0" z="0"/>
        <bsdf type="course_phong">
            <rgb name="diffuse_reflectance" value="0.2, 0.35, 0.75"/>
            <rgb name="specular_reflectance" value="0.7, 0.7, 0.7"/>
            <float name="shininess" value="4"/>
        </bsdf>
    </shape>

    <shape type="sphere">
        <point name="center" x="0" y="0" z="0"/>
        <bsdf type="course_phong">
            <rgb name="diffuse_reflectance" value="0.2, 0.35, 0.75"/>
            <rgb name="specular_reflectance" value="0.7, 0.7, 0.7"/>
            <float name="shininess" value="16"/>
        </bsdf>
    </shape>

    <shape type="sphere">
        <point name="center" x="2.3" y="0" z="0"/>
        <bsdf type="course_phong">
            <rgb name="diffuse_reflectance" value="0.2, 0.35, 0.75"/>
            <rgb name="specular_reflectance" value="0.7, 0.7, 0.7"/>
            <float name="shininess" value="64"/>
        </bsdf>
    </shape>
</scene>
