<!-- A grey sphere resting on a grey plane under the two-tone hemisphere, ambient
     only. The course's ambient ignores the plane; render it with Mitsuba's path
     integrator to see what the plane hides:
       mitsuba-phong render sphere_on_plane -D integrator=path -D spp=256 -o out/ao.exr -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="res" value="512"/>
    <default name="integrator" value="course"/>
    <default name="sampler" value="multijitter"/>

    <integrator type="$integrator"/>

    <sensor type="perspective" id="camera">
        <float name="fov" value="40"/>
        <transform name="to_world">
            <lookat origin="3, 2.2, 4" target="0, 0.8, 0" up="0, 1, 0"/>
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
        <rgb name="sky" value="0.3, 0.4, 0.6"/>
        <rgb name="ground" value="0.2, 0.1, 0.0"/>
    </emitter>

    <bsdf type="course_phong" id="grey">
        <rgb name="diffuse_reflectance" value="0.5, 0.5, 0.5"/>
        <rgb name="specular_reflectance" value="0, 0, 0"/>
    </bsdf>

    <shape type="sphere" id="sphere">
        <point name="center" x="0" y="1" z="0"/>
        <ref id="grey"/>
    </shape>

    <shape type="rectangle" id="plane">
        <transform name="to_world">
            <scale value="50"/>
            <rotate x="1" angle="-90"/>
        </transform>
        <ref id="grey"/>
    </shape>
</scene>
