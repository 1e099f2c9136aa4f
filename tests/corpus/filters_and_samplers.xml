<scene version="3.0.0">
    <!-- One scene for every reconstruction filter and sampler: -D rfilter=…, -D sampler=… -->
    <default name="rfilter" value="box"/>
    <default name="sampler" value="independent"/>
    <default name="spp" value="16"/>
    <integrator type="course"/>
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world"><lookat origin="0, 0.5, 5" target="0, 0, 0" up="0, 1, 0"/></transform>
        <sampler type="$sampler"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="12"/>
            <rfilter type="$rfilter"/></film>
    </sensor>
    <emitter type="hemisphere"/>
    <emitter type="point"><point name="position" x="2" y="3" z="4"/></emitter>
    <shape type="sphere"><bsdf type="course_phong"><rgb name="diffuse_reflectance" value="0.8, 0.3, 0.2"/></bsdf></shape>
</scene>
