<!-- The gold colour (1, 0.71, 0.29) with a white "plastic" highlight (left)
     and a highlight tinted by the object colour, "metal" (right). -->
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
            <lookat origin="0, 0.5, 6" target="0, 0, 0" up="0, 1, 0"/>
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
        <rgb name="sky" value="0.3, 0.3, 0.32"/>
        <rgb name="ground" value="0.1, 0.08, 0.05"/>
    </emitter>

    <emitter type="point" id="light">
        <point name="position" x="2" y="4" z="6"/>
        <rgb name="intensity" value="0.6, 0.6, 0.6"/>
    </emitter>

    <shape type="sphere">
        <point name="center" x="-1.15" y="0" z="0"/>
        <bsdf type="course_phong">
            <rgb name="diffuse_reflectance" value="1, 0.71, 0.29"/>
            <rgb name="specular_reflectance" value="0.5, 0.5, 0.5"/>
            <float name="shininess" value="32"/>
            <string name="specular_mode" value="plastic"/>
        </bsdf>
    </shape>

    <shape type="sphere">
        <point name="center" x="1.15" y="0" z="0"/>
        <bsdf type="course_phong">
            <rgb name="diffuse_reflectance" value="1, 0.71, 0.29"/>
            <rgb name="specular_reflectance" value="0.5, 0.5, 0.5"/>
            <float name="shininess" value="32"/>
            <string name="specular_mode" value="metal"/>
        </bsdf>
    </shape>
</scene>
