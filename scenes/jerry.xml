<!-- Jerry the Ogre, the lecture's own model, under the whole course model: two-tone
     ambient, Lambert and a Phong highlight, textured by its colour map. Model and
     colour map by Keenan Crane, public domain (meshes/JERRY.md: the source and how
     meshes/jerry.ply and meshes/jerry_diffuse.jpg were made from it). The back of the
     head is open: view it from the front. Flat ambient (ground = sky) loses the detail:
       mitsuba-phong render jerry -D ground="0.32, 0.34, 0.40" -D light="0, 0, 0" -o out/flat.exr
     -D shininess=S, -D specular=..., -D mode=metal (the highlight tinted by the colour
     map); -D spp=N, -D res=N. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="res" value="512"/>
    <default name="sky" value="0.32, 0.34, 0.40"/>
    <default name="ground" value="0.10, 0.08, 0.05"/>
    <default name="light" value="0.85, 0.85, 0.85"/>
    <default name="specular" value="0.3, 0.3, 0.3"/>
    <default name="shininess" value="32"/>
    <default name="mode" value="plastic"/>
    <default name="sampler" value="multijitter"/>

    <integrator type="course"/>

    <sensor type="perspective" id="camera">
        <float name="fov" value="34"/>
        <transform name="to_world">
            <lookat origin="0.9, 0.35, 3.1" target="0, -0.1, 0.1" up="0, 1, 0"/>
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

    <emitter type="point" id="light">
        <point name="position" x="-2" y="3" z="4"/>
        <rgb name="intensity" value="$light"/>
    </emitter>

    <shape type="ply" id="jerry">
        <string name="filename" value="meshes/jerry.ply"/>
        <bsdf type="course_phong">
            <texture type="bitmap" name="diffuse_reflectance">
                <string name="filename" value="meshes/jerry_diffuse.jpg"/>
            </texture>
            <rgb name="specular_reflectance" value="$specular"/>
            <float name="shininess" value="$shininess"/>
            <string name="specular_mode" value="$mode"/>
        </bsdf>
    </shape>
</scene>
