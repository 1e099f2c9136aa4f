<!-- The course's default scene: a unit sphere, one point light at a fixed world
     position, two-tone hemisphere ambient. -D spp=N, -D res=N, -D shininess=S. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="res" value="512"/>
    <default name="shininess" value="32"/>
    <default name="sampler" value="multijitter"/>

    <integrator type="course"/>

    <sensor type="perspective" id="camera">
        <float name="fov" value="35"/>
        <transform name="to_world">
            <lookat origin="0, 0.6, 4.5" target="0, 0, 0" up="0, 1, 0"/>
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
        <rgb name="sky" value="0.30, 0.36, 0.48"/>
        <rgb name="ground" value="0.12, 0.09, 0.06"/>
    </emitter>

    <emitter type="point" id="light">
        <point name="position" x="3" y="4" z="5"/>
        <rgb name="intensity" value="1, 1, 1"/>
    </emitter>

    <shape type="sphere" id="sphere">
        <bsdf type="course_phong">
            <rgb name="diffuse_reflectance" value="0.75, 0.22, 0.12"/>
            <rgb name="specular_reflectance" value="0.6, 0.6, 0.6"/>
            <float name="shininess" value="$shininess"/>
        </bsdf>
    </shape>
</scene>
