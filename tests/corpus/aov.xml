<scene version="3.0.0">
    <!-- Mitsuba's aov integrator, its channels after those of the path tracer it holds -->
    <integrator type="aov">
        <string name="aovs" value="dd:depth,nn:sh_normal"/>
        <integrator type="path" name="image"/>
    </integrator>
    <sensor type="perspective">
        <transform name="to_world"><lookat origin="0, 0, 4" target="0, 0, 0" up="0, 1, 0"/></transform>
        <sampler type="orthogonal"><integer name="sample_count" value="9"/></sampler>
        <film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="16"/>
            <rfilter type="catmullrom"/></film>
    </sensor>
    <emitter type="constant"/>
    <shape type="sphere"><bsdf type="diffuse"/></shape>
</scene>
