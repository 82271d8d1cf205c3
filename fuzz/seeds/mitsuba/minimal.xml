<scene version="3.0.0">
    <default name="w" value="16"/>
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world"><lookat origin="0, 0, 4" target="0, 0, 0" up="0, 1, 0"/></transform>
        <sampler type="multijitter"><integer name="sample_count" value="8"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$w"/><integer name="height" value="8"/><rfilter type="box"/></film>
    </sensor>
    <bsdf type="twosided" id="white"><bsdf type="diffuse"><rgb name="reflectance" value="0.5, 0.5, 0.5"/></bsdf></bsdf>
    <shape type="rectangle">
        <ref id="white"/>
        <emitter type="area"><rgb name="radiance" value="1, 1, 1"/></emitter>
    </shape>
    <emitter type="point"><point name="position" value="0, 1, 1"/><rgb name="intensity" value="2, 2, 2"/></emitter>
</scene>