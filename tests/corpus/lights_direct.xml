<scene version="3.0.0">
    <!-- Lights the course does not model (spot, directional) under Mitsuba's direct integrator -->
    <integrator type="direct"/>
    <sensor type="perspective">
        <transform name="to_world"><lookat origin="0, 2, 5" target="0, 0, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="4"/></sampler>
        <film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="16"/>
            <rfilter type="box"/></film>
    </sensor>
    <emitter type="spot" id="spot">
        <transform name="to_world"><lookat origin="0, 4, 2" target="0, 0, 0"/></transform>
        <rgb name="intensity" value="60"/>
    </emitter>
    <emitter type="directional" id="sun"><vector name="direction" x="-1" y="-1" z="-1"/></emitter>
    <shape type="sphere"><bsdf type="plastic"/></shape>
    <shape type="rectangle">
        <transform name="to_world"><rotate x="1" angle="-90"/><translate y="-1"/><scale value="3"/></transform>
    </shape>
</scene>
