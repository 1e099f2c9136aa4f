<scene version="3.0.0">
    <!-- included, as Mitsuba's documentation scenes include their material preview:
         the object by a named reference to the including file's "object_bsdf" -->
    <default name="spp" value="4"/>
    <integrator type="path"><integer name="max_depth" value="4"/></integrator>
    <shape type="serialized" id="object">
        <string name="filename" value="meshes/ico.serialized"/>
        <integer name="shape_index" value="0"/>
        <transform name="to_world"><scale value="0.8"/><translate z="0.8"/></transform>
        <ref name="bsdf" id="object_bsdf"/>
    </shape>
    <texture type="checkerboard" id="planetex">
        <rgb name="color0" value="0.2"/>
        <rgb name="color1" value="0.4"/>
        <transform name="to_uv"><scale x="8" y="8"/></transform>
    </texture>
    <bsdf type="diffuse" id="planemat"><ref name="reflectance" id="planetex"/></bsdf>
    <shape type="rectangle" id="plane">
        <transform name="to_world"><scale value="4"/></transform>
        <ref name="bsdf" id="planemat"/>
    </shape>
    <sensor type="perspective" id="Camera-camera">
        <string name="fov_axis" value="smaller"/>
        <float name="fov" value="35"/>
        <transform name="to_world">
            <lookat origin="3.7, -3.5, 3.3" target="0, 0, 0.7" up="0, 0, 1"/>
        </transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm" id="film">
            <integer name="width" value="24"/>
            <integer name="height" value="18"/>
            <string name="pixel_format" value="rgb"/>
            <rfilter type="gaussian"/>
        </film>
    </sensor>
    <emitter type="envmap" id="sky">
        <string name="filename" value="meshes/sky.exr"/>
        <float name="scale" value="2"/>
        <transform name="to_world"><rotate x="1" angle="90"/></transform>
    </emitter>
</scene>
