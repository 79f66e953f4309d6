"""Panels: 3D viewport sidebar (tab "PV Acc") and Render Properties > PV Accessibility."""
import bpy


class _SortedByAcc:
    """Rows in the order the designer asks for: by object and cell, or by Acc."""
    sort_by_acc: bpy.props.BoolProperty(name="Sort by Acc", default=False,
                                        description="Lowest mean Acc first")

    def draw_filter(self, context, layout):
        layout.prop(self, "sort_by_acc")

    def filter_items(self, context, data, propname):
        items = getattr(data, propname)
        flags = [self.bitflag_filter_item] * len(items)
        if not self.sort_by_acc:
            return flags, []
        order = sorted(range(len(items)), key=lambda i: items[i].acc_mean)
        new_index = [0] * len(items)
        for rank, i in enumerate(order):
            new_index[i] = rank
        return flags, new_index


class PVACC_UL_results(_SortedByAcc, bpy.types.UIList):
    """The sidebar's narrow list: one number per cell (the table has them all)."""

    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index):
        weather = item.irradiation_kwh_m2 >= 0   # a weather bake: what the designer decides with
        split = layout.split(factor=0.45 if weather else 0.62)
        split.label(text="%s #%d" % (item.object, item.cell))
        if weather:
            split.label(text="%.0f kWh/m²" % item.irradiation_kwh_m2)
        else:
            split.label(text="%.3f" % item.acc_mean)


class PVACC_UL_results_table(_SortedByAcc, bpy.types.UIList):
    """The Properties editor's wide table: every figure of a cell on its row."""

    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index):
        row = layout.row()
        split = row.split(factor=0.30)
        split.label(text="%s #%d" % (item.object, item.cell))
        cols = split.split(factor=0.30)
        if item.irradiation_kwh_m2 >= 0:
            cols.label(text="%.1f ± %.1f kWh/m²" % (item.irradiation_kwh_m2, item.irradiation_kwh_m2_stderr))
            rest = cols.split(factor=0.33)
            rest.label(text="unshaded %.1f" % item.irradiation_open_kwh_m2)
            last = rest.split(factor=0.5)
            last.label(text="SF %.3f" % item.sf_period)
            last.label(text="Acc %.3f" % item.acc_mean)
            return
        cols.label(text="%.4f ± %.4f" % (item.acc_mean, item.acc_mean_stderr))
        rest = cols.split(factor=0.33)
        rest.label(text="%.4f – %.4f" % (item.acc_min, item.acc_max))
        last = rest.split(factor=0.5)
        last.label(text="min/max %.3f" % item.acc_min_over_max)
        last.label(text="SF %.3f" % item.sf_mean)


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
    # the panel's title names it: the choice gets the whole width, so that
    # "Uniform Dome" or "CIE General Sky" is not cut to "Uniform D..."
    row = layout.row()
    row.use_property_split = False
    row.prop(props, "sky", text="")
    layout.use_property_split = True
    if props.sky == "map":   # the image carries its own ground
        layout.prop(props, "sky_image")
        return
    if props.sky == "world":   # so does the world
        layout.prop(props, "sky_world")
        return
    if props.sky == "weather":   # the file gives every hour's sky and sun
        # short labels: the sidebar gives a split property's label ~40 % of its width
        layout.prop(props, "weather_file", text="File")
        layout.prop(props, "weather_period")
        layout.prop(props, "weather_albedo", text="Albedo")
        return
    if props.sky == "cie":
        layout.prop(props, "cie_type")
    sub = layout.column(align=True)
    sub.active = props.sky == "cie" or props.sun_beam
    sub.prop(props, "sun_altitude", text="Altitude")   # the sun's (the tooltip says so)
    sub.prop(props, "sun_azimuth", text="Azimuth")
    layout.prop(props, "albedo", text="Albedo")
    layout.prop(props, "sun_beam")
    if props.sun_beam:
        layout.prop(props, "sun_beam_ratio")


def draw_quality(layout, props, context):
    layout.use_property_split = True
    layout.prop(props, "quality")
    if props.quality == "samples":
        layout.prop(props, "samples")
    row = layout.row(align=True)
    row.prop(props, "texel_size")
    row.operator("pvacc.suggest_texel_size", text="", icon='LIGHT_SUN')
    ob = context.active_object
    if ob is not None and ob.type == 'MESH':
        layout.prop_search(props, "uv_map", ob.data, "uv_layers", text="UV Map")
    else:
        layout.prop(props, "uv_map")
    toggles = layout.column(align=True)
    toggles.use_property_split = False   # a narrow sidebar would cut the labels of split rows
    toggles.prop(props, "show_preview")
    toggles.prop(props, "show_overlay")
    toggles.prop(props, "show_advanced")
    if props.show_advanced:
        col = layout.column()
        if props.quality != "samples":   # only presets have a target to override, and tiles
            col.prop(props, "target_stderr", text="Target Error (0 = preset's)")
            col.prop(props, "paired_tiles")
        col.prop(props, "margin")
        col.prop(props, "seed")
        col.prop(props, "threads")


def draw_last_error(layout, props):
    if not props.last_error:
        return
    box = layout.box()
    box.alert = True
    for line in _wrap(props.last_error, 48):
        box.label(text=line)
    if props.last_error_object and props.last_error_faces:
        op = box.operator("pvacc.select_faces", text="Select the Faces at Fault", icon='RESTRICT_SELECT_OFF')
        op.object_name = props.last_error_object
        op.faces = props.last_error_faces


def _wrap(text, width):
    words, lines, line = text.split(), [], ""
    for w in words:
        if line and len(line) + 1 + len(w) > width:
            lines.append(line)
            line = w
        else:
            line = (line + " " + w).strip()
    return lines + ([line] if line else [])


def draw_results(layout, props, table=False):
    if not len(props.results):
        layout.label(text="No results yet: bake first")
        return
    layout.template_list("PVACC_UL_results_table" if table else "PVACC_UL_results", "", props,
                         "results", props, "results_index", rows=6 if table else 4)
    if 0 <= props.results_index < len(props.results):
        r = props.results[props.results_index]
        box = layout.box()
        col = box.column(align=True)
        col.label(text="%s, cell %d (%d faces)" % (r.object, r.cell, r.faces))
        if r.irradiation_kwh_m2 >= 0:
            col.label(text="%.1f ± %.1f kWh/m² (unshaded %.1f)" % (
                r.irradiation_kwh_m2, r.irradiation_kwh_m2_stderr, r.irradiation_open_kwh_m2))
            col.label(text="shading factor %.3f" % r.sf_period)
        col.label(text="Acc mean %.4f ± %.4f" % (r.acc_mean, r.acc_mean_stderr))
        col.label(text="min %.4f  max %.4f  min/max %.4f" % (r.acc_min, r.acc_max,
                                                             r.acc_min_over_max))
        col.label(text="MAD/G %.3f %%   SF %.4f" % (r.mad_g, r.sf_mean))
        col.label(text="area %.6g m²" % r.area)
    row = layout.row(align=True)
    row.operator("pvacc.export_csv", text="CSV", icon='EXPORT')
    row.operator("pvacc.export_json", text="JSON", icon='EXPORT')
    layout.operator("pvacc.assign_preview", icon='MATERIAL')


def draw_electrical(layout, props):
    layout.use_property_split = True
    layout.prop(props, "electrical")
    if props.electrical == "off":
        return
    if props.electrical == "file":
        layout.prop(props, "layout_file")
    else:
        layout.prop(props, "module_count")
        layout.prop(props, "cells_per_group")
    if props.sky != "weather":
        layout.prop(props, "irradiance_level")
    if not props.electrical_report:
        return
    import json
    e = json.loads(props.electrical_report)
    col = layout.box().column(align=True)
    if "energy_kwh" in e:
        col.label(text="%.2f kWh over the period" % e["energy_kwh"])
        col.label(text="%.2f kWh at uniform irradiance" % e["energy_uniform_kwh"])
        col.label(text="mismatch loss %.1f %%" % (100 * e["mismatch_loss"]))
        col.label(text="%d hours with cells in reverse bias" % e["hours_with_reverse_bias"])
    else:
        col.label(text="%.2f W at the maximum power point" % e["p_mp_w"])
        col.label(text="%.2f W at uniform irradiance" % e["p_uniform_w"])
        col.label(text="mismatch loss %.1f %%" % (100 * e["mismatch_loss"]))
        for r in e["reverse_cells"][:5]:   # hot-spot risk first
            row = col.row()
            row.alert = True
            row.label(text="%s reverse %.2f V, %.2f W" % (r["cell"], r["v_v"], r["p_w"]))


class _Sidebar:
    bl_space_type = 'VIEW_3D'
    bl_region_type = 'UI'
    bl_category = "PV Acc"


class PVACC_PT_main(_Sidebar, bpy.types.Panel):
    bl_label = "PV Accessibility"

    def draw(self, context):
        self.layout.operator("pvacc.bake", icon='RENDER_STILL')
        draw_last_error(self.layout, context.scene.pvacc)


class PVACC_PT_cells(_Sidebar, bpy.types.Panel):
    bl_label = "PV Cells"
    bl_parent_id = "PVACC_PT_main"

    def draw(self, context):
        draw_cells(self.layout, context)
        col = self.layout.column(align=True)
        col.operator("pvacc.cell_grid", icon='MESH_GRID')
        col.operator("pvacc.uv_for_pv", icon='UV')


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


class PVACC_PT_electrical(_Sidebar, bpy.types.Panel):
    bl_label = "Electrical"
    bl_parent_id = "PVACC_PT_main"
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context):
        draw_electrical(self.layout, context.scene.pvacc)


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
        draw_last_error(layout, context.scene.pvacc)
        draw_sky(layout.box().column(), context.scene.pvacc)
        draw_quality(layout.box().column(), context.scene.pvacc, context)


class PVACC_PT_render_results(bpy.types.Panel):
    """The per-cell table with room for its numbers."""
    bl_label = "PV Accessibility Results"
    bl_space_type = 'PROPERTIES'
    bl_region_type = 'WINDOW'
    bl_context = "render"

    def draw(self, context):
        draw_results(self.layout, context.scene.pvacc, table=True)


classes = (PVACC_UL_results, PVACC_UL_results_table, PVACC_PT_main, PVACC_PT_cells, PVACC_PT_sky,
           PVACC_PT_quality, PVACC_PT_occluders, PVACC_PT_electrical, PVACC_PT_results, PVACC_PT_render,
           PVACC_PT_render_results)


register, unregister = bpy.utils.register_classes_factory(classes)
