"""Panels: 3D viewport sidebar (tab "PV Acc") and Render Properties > PV Accessibility."""
import bpy


class PVACC_UL_results(bpy.types.UIList):
    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index):
        row = layout.row(align=True)
        row.label(text="%s #%d" % (item.object, item.cell))
        row.label(text="%.3f ± %.3f" % (item.acc_mean, item.acc_mean_stderr))
        row.label(text="%.3f–%.3f" % (item.acc_min, item.acc_max))


def draw_cells(layout, context):
    ob = context.active_object
    col = layout.column(align=True)
    col.operator("pvacc.cell_mark_new", icon='ADD')
    col.operator("pvacc.cell_add", icon='PLUS')
    col.operator("pvacc.cell_clear", icon='X')
    col.operator("pvacc.cell_select", icon='RESTRICT_SELECT_OFF')
    if ob is not None and ob.type == 'MESH':
        layout.prop(ob.pvacc, "active_cell")


def draw_sky(layout, props):
    layout.use_property_split = True
    layout.prop(props, "sky")
    if props.sky == "cie":
        layout.prop(props, "cie_type")
    sub = layout.column(align=True)
    sub.active = props.sky == "cie" or props.sun_beam
    sub.prop(props, "sun_altitude")
    sub.prop(props, "sun_azimuth")
    layout.prop(props, "albedo")
    layout.prop(props, "sun_beam")
    if props.sun_beam:
        layout.prop(props, "sun_beam_ratio")


def draw_quality(layout, props, context):
    layout.use_property_split = True
    layout.prop(props, "quality")
    if props.quality == "samples":
        layout.prop(props, "samples")
    else:
        layout.prop(props, "target_stderr")
    layout.prop(props, "texel_size")
    layout.prop(props, "margin")
    ob = context.active_object
    if ob is not None and ob.type == 'MESH':
        layout.prop_search(props, "uv_map", ob.data, "uv_layers", text="UV Map")
    else:
        layout.prop(props, "uv_map")
    layout.prop(props, "seed")
    layout.prop(props, "threads")


def draw_results(layout, props):
    if not len(props.results):
        layout.label(text="No results yet: bake first")
        return
    layout.template_list("PVACC_UL_results", "", props, "results", props, "results_index", rows=4)
    if 0 <= props.results_index < len(props.results):
        r = props.results[props.results_index]
        box = layout.box()
        col = box.column(align=True)
        col.label(text="%s, cell %d (%d faces)" % (r.object, r.cell, r.faces))
        col.label(text="Acc mean %.4f ± %.4f" % (r.acc_mean, r.acc_mean_stderr))
        col.label(text="min %.4f  max %.4f  min/max %.4f" % (r.acc_min, r.acc_max,
                                                             r.acc_min_over_max))
        col.label(text="MAD/G %.3f %%   SF %.4f" % (r.mad_g, r.sf_mean))
        col.label(text="area %.6g m²" % r.area)
    row = layout.row(align=True)
    row.operator("pvacc.export_csv", text="CSV", icon='EXPORT')
    row.operator("pvacc.export_json", text="JSON", icon='EXPORT')
    layout.operator("pvacc.assign_preview", icon='MATERIAL')


class _Sidebar:
    bl_space_type = 'VIEW_3D'
    bl_region_type = 'UI'
    bl_category = "PV Acc"


class PVACC_PT_main(_Sidebar, bpy.types.Panel):
    bl_label = "PV Accessibility"

    def draw(self, context):
        self.layout.operator("pvacc.bake", icon='RENDER_STILL')


class PVACC_PT_cells(_Sidebar, bpy.types.Panel):
    bl_label = "PV Cells"
    bl_parent_id = "PVACC_PT_main"

    def draw(self, context):
        draw_cells(self.layout, context)


class PVACC_PT_sky(_Sidebar, bpy.types.Panel):
    bl_label = "Sky"
    bl_parent_id = "PVACC_PT_main"

    def draw(self, context):
        draw_sky(self.layout, context.scene.pvacc)


class PVACC_PT_quality(_Sidebar, bpy.types.Panel):
    bl_label = "Quality & Output"
    bl_parent_id = "PVACC_PT_main"

    def draw(self, context):
        draw_quality(self.layout, context.scene.pvacc, context)


class PVACC_PT_occluders(_Sidebar, bpy.types.Panel):
    bl_label = "Occluders"
    bl_parent_id = "PVACC_PT_main"
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context):
        ob = context.active_object
        if ob is not None:
            self.layout.prop(ob.pvacc, "exclude", text="Exclude %s" % ob.name)
        excluded = [o.name for o in context.scene.objects if o.pvacc.exclude]
        self.layout.label(text="Excluded: %s" % (", ".join(excluded) if excluded else "none"))


class PVACC_PT_results(_Sidebar, bpy.types.Panel):
    bl_label = "Results"
    bl_parent_id = "PVACC_PT_main"

    def draw(self, context):
        draw_results(self.layout, context.scene.pvacc)


class PVACC_PT_render(bpy.types.Panel):
    """Where Blender users look for bake settings: Render Properties."""
    bl_label = "PV Accessibility"
    bl_space_type = 'PROPERTIES'
    bl_region_type = 'WINDOW'
    bl_context = "render"
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context):
        layout = self.layout
        layout.operator("pvacc.bake", icon='RENDER_STILL')
        draw_sky(layout.box().column(), context.scene.pvacc)
        draw_quality(layout.box().column(), context.scene.pvacc, context)


classes = (PVACC_UL_results, PVACC_PT_main, PVACC_PT_cells, PVACC_PT_sky, PVACC_PT_quality,
           PVACC_PT_occluders, PVACC_PT_results, PVACC_PT_render)


def register():
    for c in classes:
        bpy.utils.register_class(c)


def unregister():
    for c in reversed(classes):
        bpy.utils.unregister_class(c)
