<scene version="3.0.0">
    <!-- The Cornell box as Mitsuba's documentation writes it: spectra, named
         references, a twosided wall, an area light nested in its shape -->
    <default name="spp" value="8"/>
    <integrator type="path"><integer name="max_depth" value="6"/></integrator>
    <sensor type="perspective">
        <string name="fov_axis" value="smaller"/>
        <float name="fov" value="39.3"/>
        <transform name="to_world"><lookat origin="0, 1, 3.9" target="0, 1, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="20"/><integer name="height" value="20"/>
            <rfilter type="tent"/>
        </film>
    </sensor>
    <bsdf type="diffuse" id="white">
        <spectrum name="reflectance" value="400:0.343, 500:0.747, 600:0.740, 700:0.737"/>
    </bsdf>
    <bsdf type="twosided" id="red">
        <bsdf type="diffuse">
            <spectrum name="reflectance" value="400:0.040, 500:0.058, 600:0.287, 700:0.642"/>
        </bsdf>
    </bsdf>
    <bsdf type="diffuse" id="green">
        <spectrum name="reflectance" value="400:0.092, 500:0.285, 600:0.160, 700:0.159"/>
    </bsdf>
    <shape type="rectangle" id="floor">
        <transform name="to_world"><rotate x="1" angle="-90"/></transform>
        <ref name="bsdf" id="white"/>
    </shape>
    <shape type="rectangle" id="ceiling">
        <transform name="to_world"><rotate x="1" angle="90"/><translate y="2"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="back">
        <transform name="to_world"><translate y="1" z="-1"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="redwall">
        <transform name="to_world"><rotate y="1" angle="90"/><translate x="-1" y="1"/></transform>
        <ref name="bsdf" id="red"/>
    </shape>
    <shape type="rectangle" id="greenwall">
        <transform name="to_world"><rotate y="1" angle="-90"/><translate x="1" y="1"/></transform>
        <ref id="green"/>
    </shape>
    <shape type="cube" id="box">
        <transform name="to_world"><scale value="0.3"/><rotate y="1" angle="20"/><translate x="0.3" y="0.3"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><scale value="0.25"/><rotate x="1" angle="90"/><translate y="1.98"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.78"/></bsdf>
        <emitter type="area"><spectrum name="radiance" value="400:0, 500:8, 600:15.6, 700:18.4"/></emitter>
    </shape>
</scene>
