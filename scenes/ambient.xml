<!-- Ambient on a detailed mesh with per-vertex normals (meshes/bumpy_sphere.obj,
     made by `python -m mitsuba_phong.meshes`), lit by the ambient term alone.
     Two-tone by default: the bumps show. Flat ambient (ground = sky) loses them:
       mitsuba-phong render ambient -D ground="0.85, 0.9, 1.0" -o out/flat.exr -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="res" value="512"/>
    <default name="sky" value="0.85, 0.9, 1.0"/>
    <default name="ground" value="0.15, 0.1, 0.0"/>
    <default name="sampler" value="multijitter"/>

    <integrator type="course"/>

    <sensor type="perspective" id="camera">
        <float name="fov" value="35"/>
        <transform name="to_world">
            <lookat origin="0, 1.0, 4.5" target="0, 0, 0" up="0, 1, 0"/>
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
        <rgb name="sky" value="$sky"/>
        <rgb name="ground" value="$ground"/>
    </emitter>

    <shape type="obj">
        <string name="filename" value="meshes/bumpy_sphere.obj"/>
        <bsdf type="course_phong">
            <rgb name="diffuse_reflectance" value="0.8, 0.8, 0.8"/>
            <rgb name="specular_reflectance" value="0, 0, 0"/>
        </bsdf>
    </shape>
</scene>
